# liwo_tools: shared code of the user tools (simulator, evaluation, replay, importers);
# each apps/liwo-NAME.cpp becomes the executable liwo-NAME.
file(GLOB_RECURSE tools_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(tools_srcs)
  # nlohmann_json: the JSON reports (metrics, latency, replay); private, no header of liwo_tools exposes it.
  liwo_library(liwo_tools PUBLIC_DEPS liwo_core liwo_drivers liwo_config yaml-cpp fmt::fmt
               PRIVATE_DEPS nlohmann_json::nlohmann_json)
  set(LIWO_TOOLS_LIB liwo_tools PARENT_SCOPE)
  set(tools_lib liwo_tools)
endif()
file(GLOB apps CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/liwo-*.cpp)
foreach(app ${apps})
  get_filename_component(name ${app} NAME_WE)
  add_executable(${name} ${app})
  target_link_libraries(${name} PRIVATE ${tools_lib} liwo_core liwo_drivers liwo_warnings CLI11::CLI11 fmt::fmt)
  # Where the source tree's config/ is, for tools run from the build tree (DBC, scenes).
  target_compile_definitions(${name} PRIVATE LIWO_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
  if(TARGET liwo_daemon)
    target_link_libraries(${name} PRIVATE liwo_daemon)
  endif()
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()
