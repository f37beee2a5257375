#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{"imucal: calibrate 9-DOF IMUs"};
  CLI11_PARSE(app, argc, argv);
  return 0;
}
