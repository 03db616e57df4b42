// pixood: the command-line program. Thin: parse options, call the library, print results.
#include "app.h"

int main(int argc, char** argv) { return pixood::cli::run_app(argc, argv); }
