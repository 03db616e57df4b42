#include "commands.h"
namespace pixood::cli { void add_features_command(CLI::App&) {} }
