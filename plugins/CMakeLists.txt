# Algorithm plugins. ppo_common is the one copy of the graph wrappers of operators/ppo (a static
# library compiled into each plugin); mappo/ and ippo/ are MODULE plugins that differ only in the
# critic kind they pass to it. qmix/ is QMIX (operators/qmix + the episode replay of operators/rl);
# gacrl/ is GACRL (operators/gacrl).
foreach(dir kit ppo_common mappo ippo qmix gacrl)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
