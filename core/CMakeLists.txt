# liwo_core: the estimator. Depends on Eigen and Ceres only; never on drivers/ or daemon/.
liwo_library(liwo_core PUBLIC_DEPS Eigen3::Eigen Ceres::ceres)
install(TARGETS liwo_core EXPORT liwoTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
