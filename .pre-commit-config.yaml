# pre-commit install   (then every commit runs the project's style checks on the files it touches)
# The hooks use the tools the test extra installs (.venv: ruff, cmakelang, mypy) and Debian's clang-format,
# so they need no download; scripts/lint.sh runs the same checks over the whole tree.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --fix
        language: system
        types: [python]
        exclude: ^notebooks/
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format
        language: system
        types: [python]
        exclude: ^notebooks/
      - id: clang-format
        name: clang-format
        entry: clang-format -i
        language: system
        files: ^(cpp|python/bindings)/.*\.(cpp|hpp|inc)$
      - id: cmake-format
        name: cmake-format
        entry: .venv/bin/cmake-format -c .cmake-format.yaml -i
        language: system
        files: CMakeLists\.txt$
      - id: mypy
        name: mypy
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false  # the whole package ([tool.mypy] in pyproject.toml): types cross files
        files: ^(python/assocvae/|pyproject\.toml$)
