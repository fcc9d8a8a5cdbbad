# liwo_drivers: wire protocols, sockets and capture files. Depends on core's types only (never on daemon/).
liwo_library(liwo_drivers PUBLIC_DEPS liwo_core PkgConfig::PCAP yaml-cpp PRIVATE_DEPS fmt::fmt)
install(TARGETS liwo_drivers EXPORT liwoTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
