# liwo_config: readers of liwo's YAML config files shared by liwod and the tools (config/src, headers in
# config/include/liwo/config). Depends on liwo_core and yaml-cpp only (checked by the test layering.check).
liwo_library(liwo_config PUBLIC_DEPS liwo_core PRIVATE_DEPS yaml-cpp)

# The shipped configs and DBC files, installed to etc/liwo/.
file(GLOB_RECURSE cfgs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.yaml ${CMAKE_CURRENT_SOURCE_DIR}/*.dbc)
foreach(f ${cfgs})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${f})
  get_filename_component(dir ${rel} DIRECTORY)
  install(FILES ${f} DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/liwo/${dir})
endforeach()
