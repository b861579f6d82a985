# The C++ core (no Python, no Blender), its CLI tools, its Python module, tests and benchmarks.
# Public headers in include/kagami/; the solver's own (src/solve/) only the core and its tests see.
file(GLOB_RECURSE KAGAMI_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(kagami_core STATIC ${KAGAMI_CORE_SOURCES})
# Where the landmark pass looks for its networks unless told otherwise ($KAGAMI_MODELS, --models).
set(KAGAMI_MODELS_DIR "${CMAKE_BINARY_DIR}/models" CACHE PATH "Folder of the landmark models")
set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/src/landmarks/pass.cpp APPEND PROPERTY
             COMPILE_DEFINITIONS KAGAMI_MODELS_DIR="${KAGAMI_MODELS_DIR}")
target_include_directories(kagami_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(kagami_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(kagami_core PUBLIC Eigen3::Eigen Ceres::ceres nlohmann_json::nlohmann_json
                                         ${OpenCV_LIBS})
target_include_directories(kagami_core PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(kagami_core PRIVATE -Wall -Wextra)

# Command-line tools: each native/cli/<name>.cpp becomes the executable <name> in the build root.
file(GLOB KAGAMI_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
foreach(cli_source ${KAGAMI_CLI_SOURCES})
  get_filename_component(cli_name ${cli_source} NAME_WE)
  add_executable(${cli_name} ${cli_source})
  target_link_libraries(${cli_name} PRIVATE kagami_core)
  set_target_properties(${cli_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endforeach()

if(NOT KAGAMI_SANITIZE)
# The Python module, placed inside the staged add-on package (build/addon/kagami).
# Each native/python/bind_*.cpp binds one part of the core; kagami_native.cpp puts them together.
file(GLOB KAGAMI_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/*.cpp)
pybind11_add_module(kagami_native ${KAGAMI_PYTHON_SOURCES})
target_link_libraries(kagami_native PRIVATE kagami_core)
set_target_properties(kagami_native PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/addon/kagami)
endif()

file(GLOB KAGAMI_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*.cpp)
add_executable(kagami_tests ${KAGAMI_TEST_SOURCES})
target_link_libraries(kagami_tests PRIVATE kagami_core GTest::gtest_main GTest::gmock kagami_mujoco)
target_include_directories(kagami_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(kagami_tests PRIVATE
  KAGAMI_SOURCE_DIR="${CMAKE_SOURCE_DIR}" KAGAMI_BUILD_DIR="${CMAKE_BINARY_DIR}")
set_target_properties(kagami_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
gtest_discover_tests(kagami_tests DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "KAGAMI_SOURCE_DIR=${CMAKE_SOURCE_DIR};KAGAMI_BUILD_DIR=${CMAKE_BINARY_DIR}")

if(KAGAMI_SANITIZE)
  return()
endif()
file(GLOB KAGAMI_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
add_executable(kagami_bench ${KAGAMI_BENCH_SOURCES})
target_link_libraries(kagami_bench PRIVATE kagami_core benchmark::benchmark kagami_mujoco)
target_compile_definitions(kagami_bench PRIVATE
  KAGAMI_SOURCE_DIR="${CMAKE_SOURCE_DIR}" KAGAMI_BUILD_DIR="${CMAKE_BINARY_DIR}")
set_target_properties(kagami_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
