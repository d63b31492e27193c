# The project's gates, the same as .ci/run runs: `pip install ".[dev]"`, then `pre-commit install`.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy (the package)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
      - id: interrogate
        name: docstring coverage (interrogate, >= 95 % of public definitions)
        entry: interrogate scara_mj
        language: system
        pass_filenames: false
        types: [python]
