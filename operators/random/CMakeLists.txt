# Header-only counter-based random streams shared by every numeric library.
add_library(mf_random INTERFACE)
target_include_directories(mf_random INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/marlflow>)
add_library(marlflow::random ALIAS mf_random)
