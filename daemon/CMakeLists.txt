# liwo_daemon: threads, queues, scheduling, DDS publishing and systemd notify; liwod is its executable.
file(GLOB_RECURSE daemon_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(daemon_srcs)
  liwo_library(liwo_daemon PUBLIC_DEPS liwo_core liwo_drivers CycloneDDS::ddsc PkgConfig::SYSTEMD spdlog::spdlog
    PRIVATE_DEPS fmt::fmt yaml-cpp liwo_config)
  target_include_directories(liwo_daemon PUBLIC $<BUILD_INTERFACE:${READERWRITERQUEUE_INCLUDE_DIR}>)
  file(GLOB idl_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/idl/*.idl)
  if(idl_files)
    # idlc_generate (CycloneDDS 0.10) makes an INTERFACE target whose generated .c files would be compiled again
    # into every consumer; compile them once into liwo_daemon instead and export only the header directory.
    idlc_generate(TARGET liwo_idl FILES ${idl_files} WARNINGS no-implicit-extensibility)
    get_target_property(idl_srcs liwo_idl INTERFACE_SOURCES)
    list(FILTER idl_srcs INCLUDE REGEX "\\.c$")
    target_sources(liwo_daemon PRIVATE ${idl_srcs})
    add_dependencies(liwo_daemon liwo_idl_generate)
    target_include_directories(liwo_daemon PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>)
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/liwod.cpp)
    add_executable(liwod liwod.cpp)
    target_link_libraries(liwod PRIVATE liwo_daemon liwo_warnings CLI11::CLI11)
    install(TARGETS liwod RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endif()
