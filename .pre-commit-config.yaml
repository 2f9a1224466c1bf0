# The gate of .ci/run at commit time: ruff and mypy from the project's venv and pyproject.toml configuration,
# as local hooks so nothing is fetched when committing.
# Set up once: python3 -m venv .venv && .venv/bin/pip install -e '.[test]' pre-commit && .venv/bin/pre-commit install
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (the whole configured tree, as in CI)
        entry: .venv/bin/mypy
        language: system
        types_or: [python, toml]
        pass_filenames: false
