# Kagami: one build for the native core, its Python module, the CLI tools, tests and benchmarks.
cmake_minimum_required(VERSION 3.22)
project(kagami VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# KAGAMI_SANITIZE builds the core, the command-line tools and the C++ tests under AddressSanitizer
# (with LeakSanitizer) and UndefinedBehaviorSanitizer, stopping at the first report. It is meant
# for its own build folder (build-asan): the Python module and the add-on are left out, since
# Blender cannot load a sanitized module. KAGAMI_FUZZ (clang only) builds the libFuzzer targets
# of native/fuzz instead of everything else.
option(KAGAMI_SANITIZE "Build the native tests with ASan + UBSan (own build folder)" OFF)
option(KAGAMI_FUZZ "Build only the libFuzzer targets (clang, own build folder)" OFF)
if(KAGAMI_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

# Blender 3.4 on Debian runs the system Python 3.11: build the module against it, not whatever
# python3 is first on PATH.
if(EXISTS /usr/bin/python3 AND NOT Python_EXECUTABLE)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python that Blender runs")
endif()
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio video dnn)
find_package(nlohmann_json 3 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
# MuJoCo is the independent oracle and speed peer for inverse dynamics. Its Debian CMake config
# names an include folder of qhull that the package does not need, so link the library directly.
find_library(MUJOCO_LIBRARY mujoco REQUIRED)
find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h REQUIRED)
add_library(kagami_mujoco INTERFACE)
target_link_libraries(kagami_mujoco INTERFACE ${MUJOCO_LIBRARY})
target_include_directories(kagami_mujoco INTERFACE ${MUJOCO_INCLUDE_DIR})

# The BlazePose landmark models (tools/landmark_model): fetched from npm and converted at build time.
option(KAGAMI_LANDMARK_MODELS "Fetch the BlazePose models and convert them to ONNX in build/models" ON)

enable_testing()
include(GoogleTest)
if(KAGAMI_FUZZ)
  add_subdirectory(native/fuzz)
  return()
endif()
add_subdirectory(native)
add_subdirectory(tools/landmark_model)
if(KAGAMI_SANITIZE)
  return()
endif()
find_program(BLENDER_EXECUTABLE blender REQUIRED)
add_subdirectory(addon)

# Every blender_tests/test_*.py runs in a real headless Blender with the add-on installed from
# the zip, as a user would install it.
file(GLOB BLENDER_TESTS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/blender_tests/test_*.py)
foreach(test_file ${BLENDER_TESTS})
  get_filename_component(test_name ${test_file} NAME_WE)
  add_test(NAME blender.${test_name}
    COMMAND ${BLENDER_EXECUTABLE} --background --factory-startup -noaudio --python-exit-code 1
            --python ${test_file})
  set_tests_properties(blender.${test_name} PROPERTIES
    TIMEOUT 900
    ENVIRONMENT "KAGAMI_SOURCE_DIR=${CMAKE_SOURCE_DIR};KAGAMI_BUILD_DIR=${CMAKE_BINARY_DIR};KAGAMI_ADDON_ZIP=${KAGAMI_ADDON_ZIP}")
endforeach()

# The bpy-free add-on code (kagami.core) under the system Python, which Blender also runs; the
# staged package's parent on PYTHONPATH, as for every script that imports kagami outside Blender.
add_test(NAME python.pytest
  COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python)
set_tests_properties(python.pytest PROPERTIES
  TIMEOUT 300
  ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/addon;KAGAMI_SOURCE_DIR=${CMAKE_SOURCE_DIR};KAGAMI_ADDON_ZIP=${KAGAMI_ADDON_ZIP}")

# Each writer killed with SIGKILL at random moments leaves its previous file or a complete new
# one under the target name (tools/kill_test.py; kagami-composite's run is documented there).
add_test(NAME tools.kill_test
  COMMAND ${Python_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tools/kill_test.py ${CMAKE_BINARY_DIR} --kills 20)
set_tests_properties(tools.kill_test PROPERTIES TIMEOUT 900)
