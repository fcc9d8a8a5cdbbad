file(GLOB units CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.service ${CMAKE_CURRENT_SOURCE_DIR}/*.target)
if(units)
  install(FILES ${units} DESTINATION lib/systemd/system)
endif()
