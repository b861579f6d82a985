// kagami-solve: solves a shot file into a motion file (DESIGN.md command-line contract).
#include <cstdio>

#include "kagami/version.hpp"

int main(int argc, char** argv) {
  (void)argc;
  (void)argv;
  std::fprintf(stderr, "kagami-solve %s: the solver is not built yet\n", kagami::version());
  return 2;
}
