# Examples written against the public API; each is built and run by ctest.
ar_add_main(tutorial_agent tutorial_agent.cpp)
