# Shared compile settings and small helpers; every folder's CMakeLists uses these.

add_library(liwo_warnings INTERFACE)
target_compile_options(liwo_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${LIWO_WERROR}>:-Werror>)
install(TARGETS liwo_warnings EXPORT liwoTargets)

if(LIWO_SANITIZE)
  add_compile_options(-fsanitize=${LIWO_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  # g++ 12's flow-based warnings give false positives on sanitizer-instrumented code (e.g. a memset bound of
  # 2^64-61 inside vector::resize); they stay visible as warnings, errors only in the normal builds.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    add_compile_options(-Wno-error=stringop-overflow -Wno-error=array-bounds -Wno-error=restrict
                        -Wno-error=maybe-uninitialized -Wno-error=stringop-overread -Wno-error=free-nonheap-object)
  endif()
  add_link_options(-fsanitize=${LIWO_SANITIZE})
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# liwo_library(NAME folder-target DEPS ...): a library from <folder>/src/*.cpp with public headers in include/.
function(liwo_library name)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
  if(srcs)
    add_library(${name} STATIC ${srcs})
    set(scope PUBLIC)
    target_link_libraries(${name} PRIVATE liwo_warnings ${ARG_PRIVATE_DEPS})
  else()
    add_library(${name} INTERFACE)  # headers only, so far
    set(scope INTERFACE)
  endif()
  target_include_directories(${name} ${scope}
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${name} ${scope} ${ARG_PUBLIC_DEPS})
  add_library(liwo::${name} ALIAS ${name})
endfunction()
