"""The generated demo world and the `cocotasks demo` pipeline."""
