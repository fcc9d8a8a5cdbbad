# Shows that cmake/check_layering.cmake fails on each kind of breach (CTest: layering.selftest):
#   cmake -DCHECK=cmake/check_layering.cmake -DWORK=<scratch folder> -P cmake/check_layering_selftest.cmake
# A small tree that keeps every rule must pass; then the same tree with one breach at a time must fail and name
# the breach (file and rule, or target and dependency).
cmake_minimum_required(VERSION 3.25)
if(NOT CHECK OR NOT WORK)
  message(FATAL_ERROR "check_layering_selftest: give -DCHECK=<check_layering.cmake> -DWORK=<scratch folder>")
endif()

set(good_links
  "liwo_core=Eigen3::Eigen,Ceres::ceres"
  "liwo_drivers=liwo_core,PkgConfig::PCAP,yaml-cpp"
  "liwo_config=liwo_warnings,yaml-cpp,liwo_core"
  "liwo_daemon=liwo_warnings,fmt::fmt,yaml-cpp,liwo_config::@(0x55d0c0ffee),liwo_core,liwo_drivers"
  "liwo_tools=liwo_core,liwo_drivers,liwo_config"
  "liwod=liwo_daemon,liwo_warnings,CLI11::CLI11")

# Writes the tree that keeps every rule: each layer includes what it may.
function(write_good_tree dir)
  file(REMOVE_RECURSE "${dir}")
  file(WRITE "${dir}/core/include/liwo/core/types.hpp" "#pragma once\n#include <vector>\n#include <Eigen/Core>\n")
  file(WRITE "${dir}/core/src/types.cpp" "#include \"liwo/core/types.hpp\"\n")
  file(WRITE "${dir}/drivers/src/dbc.cpp" "#include <liwo/core/types.hpp>\n#include <pcap/pcap.h>\n")
  file(WRITE "${dir}/config/src/yaml.cpp"
       "#include \"liwo/config/yaml.hpp\"\n#include \"liwo/core/types.hpp\"\n#include <yaml-cpp/yaml.h>\n")
  file(WRITE "${dir}/config/include/liwo/config/yaml.hpp" "#pragma once\n")
  file(WRITE "${dir}/config/dbc/car.dbc" "BO_ 1 X: 8 Y\n")
  file(WRITE "${dir}/daemon/src/config.cpp"
       "#include <liwo/config/yaml.hpp>\n#include \"liwo/drivers/dbc.hpp\"\n#include \"config_reader.hpp\"\n")
  file(WRITE "${dir}/tools/src/run.cpp" "#include \"liwo/daemon/config.hpp\"\n#include \"liwo/config/yaml.hpp\"\n")
  file(WRITE "${dir}/tests/unit/all_test.cpp" "#include \"liwo/tools/run.hpp\"\n#include \"liwo/daemon/x.hpp\"\n")
  string(REPLACE ";" "\n" text "${good_links}")
  file(WRITE "${dir}/links.txt" "${text}\n")
endfunction()

set(failures "")
# Runs the check on `dir`; expect "pass" or "fail"; with fail, the output must contain `text`.
function(run_check name dir expect text)
  execute_process(COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${dir} -DLINKS=${dir}/links.txt -P ${CHECK}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  set(ok TRUE)
  if(expect STREQUAL "pass" AND NOT rc EQUAL 0)
    set(ok FALSE)
  elseif(expect STREQUAL "fail")
    string(FIND "${out}" "${text}" at)
    if(rc EQUAL 0 OR at EQUAL -1)
      set(ok FALSE)
    endif()
  endif()
  if(ok)
    message("layering selftest: ${name}: ${expect} as expected")
  else()
    message("layering selftest: ${name}: expected ${expect} ${text}, got exit ${rc}:\n${out}")
    set(failures "${failures};${name}" PARENT_SCOPE)
  endif()
endfunction()

set(tree "${WORK}/tree")
write_good_tree("${tree}")
run_check("tree keeping every rule" "${tree}" pass "")

# One include breach per case: folder/file, the line, the text the check must print.
set(include_cases
  "core/src/bad.cpp|#include \"liwo/daemon/pipeline.hpp\"|include: core/src/bad.cpp: 'liwo/daemon/pipeline.hpp' (core may not use daemon)"
  "core/include/liwo/core/bad.hpp|#include <liwo/config/estimator_config_yaml.hpp>|(core may not use config)"
  "core/src/bad2.cpp|#include <liwo/drivers/dbc.hpp>|(core may not use drivers)"
  "core/src/bad3.cpp|  #  include \"liwo/tools/metrics.hpp\"|(core may not use tools)"
  "drivers/src/bad.cpp|#include \"liwo/tools/replay.hpp\"|(drivers may not use tools)"
  "drivers/include/liwo/drivers/bad.hpp|#include <liwo/daemon/queues.hpp>|(drivers may not use daemon)"
  "config/src/bad.cpp|#include \"liwo/drivers/dbc.hpp\"|include: config/src/bad.cpp: 'liwo/drivers/dbc.hpp' (config may not use drivers)"
  "config/include/liwo/config/bad.hpp|#include <liwo/daemon/config.hpp>|(config may not use daemon)"
  "config/src/bad2.cpp|#include \"../../tools/include/liwo/tools/metrics.hpp\"|(config may not use tools)"
  "daemon/src/bad.cpp|#include <liwo/tools/estimator_config_yaml.hpp>|include: daemon/src/bad.cpp: 'liwo/tools/estimator_config_yaml.hpp' (daemon may not use tools)"
  "daemon/liwod.cpp|#include \"../tools/include/liwo/tools/metrics.hpp\"|(daemon may not use tools)")
foreach(c ${include_cases})
  string(REPLACE "|" ";" parts "${c}")
  list(GET parts 0 file)
  list(GET parts 1 line)
  list(GET parts 2 text)
  write_good_tree("${tree}")
  file(WRITE "${tree}/${file}" "// a breach\n${line}\n")
  run_check("${file} with ${line}" "${tree}" fail "${text}")
endforeach()

# One link breach per case: the target's line replaced, the text the check must print.
set(link_cases
  "liwo_daemon=liwo_core,liwo_drivers,liwo_config,liwo_tools|link: liwo_daemon links liwo_tools"
  "liwo_daemon=liwo_core,liwo_tools::@(0x55d0c0ffee)|link: liwo_daemon links liwo_tools"
  "liwo_daemon=liwo_core,liwo_helper\nliwo_helper=fmt::fmt,liwo_tools|link: liwo_daemon links liwo_tools"
  "liwod=liwo_daemon,liwo_tools|link: liwod links liwo_tools"
  "liwo_core=Eigen3::Eigen,liwo_drivers|link: liwo_core links liwo_drivers"
  "liwo_core=Eigen3::Eigen,liwo_daemon|link: liwo_core links liwo_daemon"
  "liwo_drivers=liwo_core,liwo_daemon|link: liwo_drivers links liwo_daemon"
  "liwo_config=liwo_core,yaml-cpp,liwo_drivers|link: liwo_config links liwo_drivers"
  "liwo_config=liwo_core,yaml-cpp,fmt::fmt|link: liwo_config links fmt::fmt (allowed: liwo_core, yaml-cpp)")
foreach(c ${link_cases})
  string(REPLACE "|" ";" parts "${c}")
  list(GET parts 0 replacement)
  list(GET parts 1 text)
  string(REPLACE "\\n" "\n" replacement "${replacement}")
  string(REGEX MATCH "^[^=]+" target "${replacement}")
  write_good_tree("${tree}")
  set(lines "")
  foreach(l ${good_links})
    if(NOT l MATCHES "^${target}=")
      string(APPEND lines "${l}\n")
    endif()
  endforeach()
  file(WRITE "${tree}/links.txt" "${lines}${replacement}\n")
  run_check("links ${replacement}" "${tree}" fail "${text}")
endforeach()

# A source of 601 lines anywhere in the project folders; 600 is still fine.
write_good_tree("${tree}")
string(REPEAT "int x;\n" 600 body)
file(WRITE "${tree}/tools/src/long.cpp" "${body}")
run_check("a 600-line source" "${tree}" pass "")
file(APPEND "${tree}/tools/src/long.cpp" "int y;\n")
run_check("a 601-line source" "${tree}" fail "size: tools/src/long.cpp has 601 lines (at most 600)")

file(REMOVE_RECURSE "${WORK}")
if(failures)
  message(FATAL_ERROR "layering selftest: failed:${failures}")
endif()
message("layering selftest: ok, every breach was caught")
