# cmake-format (cmakelang): the test command checks the CMake files with `cmake-format --check`
format:
  line_width: 100
  tab_size: 2
  dangle_parens: false
markup:
  enable_markup: false
