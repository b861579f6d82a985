# BlazePose GHUM (MediaPipe, Apache-2.0) for the landmark pass: fetched once from npm by
# fetch_pose_package.py into build/models/tflite, converted to ONNX by tflite2onnx.py into
# build/models (docs/landmarks.md).
set(KAGAMI_MODEL_DIR ${CMAKE_BINARY_DIR}/models CACHE INTERNAL "Converted landmark models")
set(KAGAMI_MODEL_FILES "" CACHE INTERNAL "")
set(KAGAMI_ADDON_MODEL_FILES "" CACHE INTERNAL "")
if(NOT KAGAMI_LANDMARK_MODELS)
  message(WARNING "KAGAMI_LANDMARK_MODELS=OFF: no landmark models in build/models or the add-on; "
    "kagami-landmarks and the solver's landmark term will report them missing")
  target_compile_definitions(kagami_tests PRIVATE KAGAMI_NO_LANDMARK_MODELS)
  return()
endif()
# The converter runs in Debian's Python, which has python3-onnx and python3-flatbuffers, whatever
# Python the module is built for (a zip for another Blender's Python builds its own module).
if(EXISTS /usr/bin/python3)
  set(KAGAMI_MODEL_PYTHON /usr/bin/python3 CACHE FILEPATH "Python that converts the landmark models")
else()
  set(KAGAMI_MODEL_PYTHON ${Python_EXECUTABLE} CACHE FILEPATH "Python that converts the landmark models")
endif()
execute_process(COMMAND ${KAGAMI_MODEL_PYTHON} -c "import onnx, flatbuffers"
  RESULT_VARIABLE kagami_model_python OUTPUT_QUIET ERROR_QUIET)
if(NOT kagami_model_python EQUAL 0)
  message(FATAL_ERROR "The landmark models need python3-onnx and python3-flatbuffers for "
    "${KAGAMI_MODEL_PYTHON} (apt-get install python3-onnx python3-flatbuffers), or configure with "
    "-DKAGAMI_LANDMARK_MODELS=OFF")
endif()

set(landmark_model_names pose_landmark_lite pose_landmark_full pose_landmark_heavy pose_detection)
set(pose_tflite_dir ${KAGAMI_MODEL_DIR}/tflite)
set(pose_tflite "")
foreach(model ${landmark_model_names})
  list(APPEND pose_tflite ${pose_tflite_dir}/${model}.tflite)
endforeach()
# The tarball stays in build/models/tflite, so this runs once; rerun it only by deleting that.
add_custom_command(OUTPUT ${pose_tflite}
  COMMAND ${KAGAMI_MODEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/fetch_pose_package.py --out ${pose_tflite_dir}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fetch_pose_package.py
  COMMENT "Fetching @mediapipe/pose (BlazePose models) with npm" VERBATIM)

set(converter ${CMAKE_CURRENT_SOURCE_DIR}/tflite2onnx.py ${CMAKE_CURRENT_SOURCE_DIR}/tflite_schema.py)
set(model_files "")
foreach(model ${landmark_model_names})
  set(onnx ${KAGAMI_MODEL_DIR}/${model}.onnx)
  add_custom_command(OUTPUT ${onnx}
    COMMAND ${KAGAMI_MODEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tflite2onnx.py
            ${pose_tflite_dir}/${model}.tflite -o ${onnx}
    DEPENDS ${pose_tflite_dir}/${model}.tflite ${converter}
    COMMENT "Converting ${model}.tflite to ONNX" VERBATIM)
  list(APPEND model_files ${onnx})
endforeach()
foreach(notice NOTICE.md LICENSE-Apache-2.0.txt)
  add_custom_command(OUTPUT ${KAGAMI_MODEL_DIR}/${notice}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${notice} ${KAGAMI_MODEL_DIR}/${notice}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${notice} VERBATIM)
  list(APPEND model_files ${KAGAMI_MODEL_DIR}/${notice})
endforeach()
set(KAGAMI_MODEL_FILES ${model_files} CACHE INTERNAL "The ONNX models and their licence notes")

# The models the add-on zip carries (kagami/models), with the licence notes: `full` for the
# landmark pass, `heavy` for shots seen from behind (far fewer left/right swaps), the detector.
set(KAGAMI_ADDON_LANDMARK_MODELS "pose_landmark_full;pose_landmark_heavy;pose_detection" CACHE STRING
  "Landmark models (names from build/models) shipped in the add-on zip")
set(addon_files ${KAGAMI_MODEL_DIR}/NOTICE.md ${KAGAMI_MODEL_DIR}/LICENSE-Apache-2.0.txt)
foreach(model ${KAGAMI_ADDON_LANDMARK_MODELS})
  if(NOT model IN_LIST landmark_model_names)
    message(FATAL_ERROR "KAGAMI_ADDON_LANDMARK_MODELS: no model named '${model}' "
      "(the models are ${landmark_model_names})")
  endif()
  list(APPEND addon_files ${KAGAMI_MODEL_DIR}/${model}.onnx)
endforeach()
set(KAGAMI_ADDON_MODEL_FILES ${addon_files} CACHE INTERNAL "Model files staged into the add-on")
add_custom_target(landmark_models ALL DEPENDS ${model_files})
add_dependencies(kagami_tests landmark_models)
