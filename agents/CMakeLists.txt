# ar::agents — agents written against ar::framework. The rollout/V-learning issue adds the
# first one; until then this is an interface library so the layout and dependency direction exist.
add_library(ar_agents INTERFACE)
add_library(ar::agents ALIAS ar_agents)
target_link_libraries(ar_agents INTERFACE ar::framework)
