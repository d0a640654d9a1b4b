#pragma once
// The compare_agents program as a library function, so that a program of the user's own can
// register an agent or a horizon rule from its own translation unit and then run the very same
// main (examples/custom_rule.cpp does this).

namespace ar {

/// Parses argv like the compare_agents executable and runs the comparison. Returns the exit code
/// (0; 1 when some runs diverged; 2 on bad input or any other error, after printing the reason).
int compare_agents_main(int argc, char** argv);

}  // namespace ar
