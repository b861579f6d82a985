# libFuzzer targets, one per file the tools read (tools/fuzz.sh runs them). Configured on its own
# with clang: cmake -S . -B build-fuzz -DKAGAMI_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KAGAMI_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
set(KAGAMI_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
# Only the readers: the solver, photometric terms and metrics are not needed to parse a file.
set(KAGAMI_SRC ${CMAKE_SOURCE_DIR}/native/src)
add_library(kagami_readers STATIC
  ${KAGAMI_SRC}/body.cpp ${KAGAMI_SRC}/camera.cpp ${KAGAMI_SRC}/footage.cpp
  ${KAGAMI_SRC}/kinematics.cpp ${KAGAMI_SRC}/motion.cpp ${KAGAMI_SRC}/pose.cpp
  ${KAGAMI_SRC}/settings.cpp ${KAGAMI_SRC}/shot.cpp ${KAGAMI_SRC}/spline.cpp
  ${KAGAMI_SRC}/atomic_file.cpp ${KAGAMI_SRC}/landmarks/file.cpp
  ${KAGAMI_SRC}/landmarks/mapping.cpp ${KAGAMI_SRC}/landmarks/sha256.cpp)
target_include_directories(kagami_readers PUBLIC ${CMAKE_SOURCE_DIR}/native/include
                                                 ${OpenCV_INCLUDE_DIRS})
target_link_libraries(kagami_readers PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
                                            ${OpenCV_LIBS})
target_compile_options(kagami_readers PRIVATE ${KAGAMI_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
target_link_options(kagami_readers PUBLIC -fsanitize=address,undefined)

foreach(target shot motion body landmarks)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE kagami_readers)
  target_compile_options(fuzz_${target} PRIVATE ${KAGAMI_FUZZ_FLAGS} -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_compile_definitions(fuzz_${target} PRIVATE KAGAMI_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  set_target_properties(fuzz_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endforeach()
