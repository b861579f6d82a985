# BlazePose GHUM (MediaPipe, Apache-2.0) for the landmark pass: fetched once from npm by
# fetch_pose_package.py into build/models/tflite (docs/landmarks.md).
option(KAGAMI_LANDMARK_MODELS "Fetch the BlazePose models and convert them to ONNX in build/models" ON)
set(KAGAMI_MODEL_DIR ${CMAKE_BINARY_DIR}/models CACHE INTERNAL "Converted landmark models")
if(NOT KAGAMI_LANDMARK_MODELS)
  message(WARNING "KAGAMI_LANDMARK_MODELS=OFF: no landmark models in build/models or the add-on; "
    "kagami-landmarks and the solver's landmark term will report them missing")
  return()
endif()

set(pose_tflite_dir ${KAGAMI_MODEL_DIR}/tflite)
set(pose_tflite "")
foreach(model pose_landmark_lite pose_landmark_full pose_landmark_heavy pose_detection)
  list(APPEND pose_tflite ${pose_tflite_dir}/${model}.tflite)
endforeach()
# The tarball stays in build/models/tflite, so this runs once; rerun it only by deleting that.
add_custom_command(OUTPUT ${pose_tflite}
  COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/fetch_pose_package.py --out ${pose_tflite_dir}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fetch_pose_package.py
  COMMENT "Fetching @mediapipe/pose (BlazePose models) with npm" VERBATIM)
add_custom_target(landmark_models ALL DEPENDS ${pose_tflite})
