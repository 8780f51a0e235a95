repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # the ruff the test extra pins
    hooks:
      - id: ruff-check
      - id: ruff-format
  - repo: local
    hooks:
      - id: mypy
        name: mypy redres
        entry: mypy redres
        language: system
        types: [python]
        pass_filenames: false
