r"""A URDF reader for kinematics: the links, the joints, and one serial chain through them.

Only what the kinematics needs is read, with :mod:`xml.etree.ElementTree`: the ``<link>`` and
``<joint>`` elements that are direct children of ``<robot>`` (so the ``<joint name=...>`` entries
of ``<transmission>``, ``<ros2_control>`` and ``<gazebo>`` blocks are ignored), each joint's
``<parent>``, ``<child>``, ``<origin>``, ``<axis>``, ``<limit>`` and ``<mimic>``, and, when asked for
(:meth:`URDF.collisions`), a link's ``<collision>`` geometry. Inertia and visual geometry are
ignored, and so are elements in another XML namespace; a xacro source (``<xacro:...>``
elements) is refused. Nothing is printed.

A joint's frame is its child link's frame. With the joint's ``<origin>`` transform
:math:`T_o` (``xyz``, and ``rpy`` as :math:`R = R_z(y) R_y(p) R_x(r)`) and its unit ``<axis>``
:math:`a`, the child frame in the parent frame is

.. math:: T_o\,\mathrm{Rot}(a, q) \ \text{(revolute, continuous)}, \qquad
          T_o\,\mathrm{Trans}(a\,q) \ \text{(prismatic)}, \qquad T_o \ \text{(fixed)}.

Example:
    >>> from redres.model.robots import urdf
    >>> model = urdf.load("ur5_robot.urdf")  # doctest: +SKIP
    >>> chain = model.chain("ee_link")  # doctest: +SKIP
    >>> [j.name for j in chain.movable]  # doctest: +SKIP
    ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint', ...]
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...._io import access_error
from ....exceptions import FileAccessError, FileFormatError, InvalidProblemError, UnknownPointError
from .chain import Chain
from .elements import Collision, Joint, read_collision, read_joint

__all__ = ["URDF", "load"]


@dataclass(frozen=True)
class URDF:
    """The kinematic tree of a URDF: links and joints, by name, in file order.

    Attributes:
        name: The ``<robot name=...>``.
        links: Every link name.
        joints: Every joint, ``{name: Joint}``.
        roots: The links that are no joint's child (a valid URDF has exactly one).
        source: The file it was read from, or None for XML text (mesh paths are relative to it).
    """

    name: str
    links: tuple[str, ...]
    joints: dict[str, Joint]
    roots: tuple[str, ...]
    source: Path | None = None
    elements: dict[str, ET.Element] = field(default_factory=dict, repr=False, compare=False)

    def collisions(self, link: str) -> tuple[Collision, ...]:
        """The ``<collision>`` elements of a link, in file order (read on demand).

        Raises:
            UnknownPointError: ``link`` is not a link.
            FileFormatError: a ``<collision>`` without one known geometry, or a bad number
                (the link and the element named).
        """
        if link not in self.links:
            raise UnknownPointError(link, self.links)
        where = f"{self.source or 'the URDF'}: link {link!r}"
        el = self.elements.get(link)
        return () if el is None else tuple(read_collision(c, link, where) for c in el if c.tag == "collision")

    @property
    def parent_joint(self) -> dict[str, Joint]:
        """The joint whose child is a link, ``{child link: Joint}`` (roots have none)."""
        return {j.child: j for j in self.joints.values()}

    def path(self, end_effector: str, root: str | None = None) -> tuple[Joint, ...]:
        """The joints from ``root`` down to the link ``end_effector``, fixed ones included.

        Args:
            end_effector: A link name.
            root: A link above ``end_effector``; default the root of the tree it is in (which
                must be the only root of the URDF).

        Raises:
            UnknownPointError: ``end_effector`` or ``root`` is not a link.
            InvalidProblemError: ``root`` is not above ``end_effector``, or the URDF has several
                roots and ``root`` is not given.
        """
        if not self.links:
            raise InvalidProblemError(
                f"the URDF {self.name!r} has no <link> (a xacro file? expand it with xacro first)"
            )
        for link in (end_effector, root):
            if link is not None and link not in self.links:
                raise UnknownPointError(link, self.links)
        if root is None and len(self.roots) > 1:
            raise InvalidProblemError(
                f"the URDF has several root links ({', '.join(self.roots)}); give root= one of them"
            )
        up = self.parent_joint
        path: list[Joint] = []
        link = end_effector
        while link != root and link in up:
            if len(path) > len(self.joints):  # a URDF built by hand with a loop (load refuses them)
                raise InvalidProblemError(f"the joints above link {end_effector!r} form a loop")
            path.append(up[link])
            link = up[link].parent
        if root is not None and link != root:
            above = [j.parent for j in path]
            raise InvalidProblemError(
                f"link {root!r} is not above {end_effector!r}; the links above it are: "
                + (", ".join(above) if above else "none (it is a root)")
            )
        return tuple(reversed(path))

    def chain(self, end_effector: str, joints: Sequence[str] | None = None, root: str | None = None) -> Chain:
        """The serial chain from ``root`` to the link ``end_effector``.

        Args:
            end_effector: The link whose frame is the end effector.
            joints: The movable joints of that chain, in order from the root; None takes them
                all. A given list is checked against them (it cannot leave one out: fixing a
                joint silently would change the kinematics).
            root: The base link; default the URDF's root link.

        Raises:
            UnknownPointError: ``end_effector`` or ``root`` is not a link.
            InvalidProblemError: a joint of the chain is floating, planar or a mimic joint, an
                axis is zero, the chain has no movable joint, or ``joints`` is not the chain's
                movable joints in order (the message lists them).
        """
        path = self.path(end_effector, root)
        root = root if root is not None else (path[0].parent if path else end_effector)
        where = f"the chain from {root!r} to {end_effector!r}"
        for j in path:
            if j.type in ("floating", "planar"):
                raise InvalidProblemError(
                    f"joint {j.name!r} on {where} is {j.type}; a chain can have revolute, continuous, "
                    "prismatic and fixed joints (choose root= below it)"
                )
            if j.mimic is not None:
                raise InvalidProblemError(
                    f"joint {j.name!r} on {where} mimics joint {j.mimic!r}; mimic (coupled) joints are "
                    "not supported"
                )
            if j.movable and not np.linalg.norm(j.axis) > 0:
                raise InvalidProblemError(f"joint {j.name!r} has a zero axis {j.axis.tolist()}")
        movable = tuple(j for j in path if j.movable)
        names = [j.name for j in movable]
        valid = ", ".join(names) if names else "none"
        if not movable:
            raise InvalidProblemError(f"{where} has no movable joint")
        if joints is not None:
            if isinstance(joints, str):
                raise InvalidProblemError(f"joints must be a list of joint names, got the string {joints!r}")
            joints = list(joints)
            unknown = [k for k in joints if k not in self.joints]
            if unknown:
                raise InvalidProblemError(
                    f"URDF has no joint(s) {unknown}; the movable joints of {where} are: {valid}"
                )
            fixed = [k for k in joints if not self.joints[k].movable]
            if fixed:
                kinds = ", ".join(f"{k!r} ({self.joints[k].type})" for k in fixed)
                raise InvalidProblemError(
                    f"joint(s) {kinds} are not movable; the movable joints of {where} are: {valid}"
                )
            off = [k for k in joints if k not in names]
            if off:
                raise InvalidProblemError(
                    f"joint(s) {off} are not on {where}; its movable joints are: {valid}"
                )
            if len(set(joints)) != len(joints):
                dup = sorted({k for k in joints if joints.count(k) > 1})
                raise InvalidProblemError(
                    f"joint(s) {dup} are listed twice; the movable joints of {where} are: {valid}"
                )
            left = [k for k in names if k not in joints]
            if left:
                raise InvalidProblemError(
                    f"joints leaves out {left}, which are on {where}; a chain moves all of its joints "
                    f"(give them all, in order: {valid}, or choose root= / end_effector= for a sub-chain)"
                )
            if joints != names:
                raise InvalidProblemError(
                    f"joints must be in chain order from {root!r}: {valid}; got {joints}"
                )
        return Chain(root, end_effector, path, movable)


def load(source: str | os.PathLike | bytes) -> URDF:
    """Read a URDF.

    Args:
        source: A path to a URDF file, or the URDF itself as an XML string (a string whose
            first non-blank character is ``<``) or bytes.

    Returns:
        The kinematic tree.

    Raises:
        FileAccessError: ``source`` is a path that does not exist, a folder, or unreadable.
        FileFormatError: the text is not XML, its root element is not ``<robot>``, or a link or
            joint is malformed (a missing name, an unknown joint type or link, a bad number, a
            link that is the child of two joints, joints that form a loop: each named).
    """
    text: str | bytes
    if isinstance(source, bytes):
        text, where = source, "the URDF"
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        text, where = source.lstrip(), "the URDF"  # an XML declaration must come first
    elif isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.exists():
            raise FileAccessError(
                f"no URDF file {str(path)!r} (a URDF given as XML text must start with '<')"
            )
        try:
            text, where = path.read_bytes(), str(path)
        except OSError as e:
            raise access_error(path, e, "read the URDF") from e
    else:
        raise InvalidProblemError(f"a URDF must be a path or XML text, got {type(source).__name__}")
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as e:
        raise FileFormatError(f"{where}: not valid XML ({e})") from e
    if robot.tag.startswith("{"):  # a default namespace: read its tags as plain URDF tags
        ns = robot.tag[: robot.tag.index("}") + 1]
        for el in robot.iter():
            if isinstance(el.tag, str) and el.tag.startswith(ns):
                el.tag = el.tag[len(ns) :]
    if robot.tag != "robot":
        raise FileFormatError(f"{where}: the root element is <{robot.tag}>, not <robot>")
    if any("xacro" in el.tag for el in robot):
        raise FileFormatError(
            f"{where}: a xacro file, not a URDF; expand it first (xacro file.xacro > file.urdf)"
        )
    links: list[str] = []
    elements: dict[str, ET.Element] = {}
    for el in robot:
        if el.tag == "link":
            name = el.get("name")
            if not name:
                raise FileFormatError(f"{where}: a <link> without a name")
            if name in links:
                raise FileFormatError(f"{where}: link {name!r} is defined twice")
            links.append(name)
            elements[name] = el
    joints: dict[str, Joint] = {}
    for el in robot:
        if el.tag == "joint":
            j = read_joint(el, where)
            if j.name in joints:
                raise FileFormatError(f"{where}: joint {j.name!r} is defined twice")
            for link in (j.parent, j.child):
                if link not in links:
                    raise FileFormatError(
                        f"{where}: joint {j.name!r} refers to link {link!r}, which has no <link>"
                    )
            joints[j.name] = j
    up = _tree(links, joints, where)
    roots = tuple(link for link in links if link not in up)
    source_path = None if where == "the URDF" else Path(where).resolve()
    return URDF(robot.get("name", ""), tuple(links), joints, roots, source_path, elements)


def _tree(links: Sequence[str], joints: dict[str, Joint], where: str) -> dict[str, Joint]:
    """``{child link: joint}``, refusing a link with two parent joints and a loop of joints."""
    up: dict[str, Joint] = {}
    for j in joints.values():
        if j.child in up:
            raise FileFormatError(
                f"{where}: link {j.child!r} is the child of two joints ({up[j.child].name!r}, {j.name!r}); "
                "a URDF's joints form a tree, each link the child of one joint at most"
            )
        up[j.child] = j
    loop = _loop(links, up)
    if loop:
        names = ", ".join(f"{j.name!r} ({j.parent} -> {j.child})" for j in loop)
        raise FileFormatError(
            f"{where}: the joints {names} form a loop; a URDF's joints form a tree (closed chains "
            "are not supported)"
        )
    return up


def _loop(links: Sequence[str], up: dict[str, Joint]) -> list[Joint]:
    """The joints of a loop of parent links, from parent to child (empty if there is none).

    Every link is walked up once (O(links)): a walk stops at a root, at a link an earlier walk
    passed, or at a link of its own walk, which closes a loop.
    """
    done: set[str] = set()
    for start in links:
        walk: dict[str, int] = {}
        link = start
        while link in up and link not in done:
            if link in walk:
                cycle = list(walk)[walk[link] :]
                return [up[c] for c in reversed(cycle)]
            walk[link] = len(walk)
            link = up[link].parent
        done.update(walk)
    return []
