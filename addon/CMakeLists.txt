# Stages the add-on package with its native module in build/addon/kagami and zips it
# (build/kagami-addon.zip) for Preferences > Add-ons > Install.
file(GLOB_RECURSE KAGAMI_ADDON_FILES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/kagami/*.py ${CMAKE_CURRENT_SOURCE_DIR}/kagami/*.json
  ${CMAKE_CURRENT_SOURCE_DIR}/kagami/*.md ${CMAKE_CURRENT_SOURCE_DIR}/kagami/*.txt)
set(KAGAMI_STAGED_FILES "")
foreach(addon_file ${KAGAMI_ADDON_FILES})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${addon_file})
  set(staged ${CMAKE_BINARY_DIR}/addon/${rel})
  add_custom_command(OUTPUT ${staged}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${addon_file} ${staged}
    DEPENDS ${addon_file} VERBATIM)
  list(APPEND KAGAMI_STAGED_FILES ${staged})
endforeach()



# The CC0 MakeHuman body, garments and hair cards the dressing uses ship inside the add-on
# (kagami/assets/makehuman, with their licence notes), copied from ../shared at build time.
set(KAGAMI_ASSET_SOURCE ${CMAKE_SOURCE_DIR}/../shared/assets/makehuman CACHE PATH
  "MakeHuman assets (base.obj, clothes/, hair/) to ship inside the add-on")
if(EXISTS ${KAGAMI_ASSET_SOURCE}/base.obj)
  file(GLOB_RECURSE KAGAMI_ASSET_FILES CONFIGURE_DEPENDS
    ${KAGAMI_ASSET_SOURCE}/*.obj ${KAGAMI_ASSET_SOURCE}/*.mhclo ${KAGAMI_ASSET_SOURCE}/*.mhmat
    ${KAGAMI_ASSET_SOURCE}/*.mhskel ${KAGAMI_ASSET_SOURCE}/*.mhw ${KAGAMI_ASSET_SOURCE}/*.md
    ${KAGAMI_ASSET_SOURCE}/*.txt)
  foreach(asset_file ${KAGAMI_ASSET_FILES})
    file(RELATIVE_PATH rel ${KAGAMI_ASSET_SOURCE} ${asset_file})
    set(staged ${CMAKE_BINARY_DIR}/addon/kagami/assets/makehuman/${rel})
    add_custom_command(OUTPUT ${staged}
      COMMAND ${CMAKE_COMMAND} -E copy_if_different ${asset_file} ${staged}
      DEPENDS ${asset_file} VERBATIM)
    list(APPEND KAGAMI_STAGED_ASSETS ${staged})
  endforeach()
else()
  message(WARNING "MakeHuman assets not found at ${KAGAMI_ASSET_SOURCE}: the add-on will dress "
    "only where ../shared/assets/makehuman exists beside its source")
endif()

# The landmark models (tools/landmark_model) with their Apache-2.0 notice, in kagami/models.
set(KAGAMI_STAGED_MODELS "")
foreach(model_file ${KAGAMI_ADDON_MODEL_FILES})
  get_filename_component(name ${model_file} NAME)
  set(staged ${CMAKE_BINARY_DIR}/addon/kagami/models/${name})
  add_custom_command(OUTPUT ${staged}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${model_file} ${staged}
    DEPENDS ${model_file} VERBATIM)
  list(APPEND KAGAMI_STAGED_MODELS ${staged})
endforeach()

set(KAGAMI_ADDON_ZIP ${CMAKE_BINARY_DIR}/kagami-addon.zip CACHE INTERNAL "")
add_custom_command(OUTPUT ${KAGAMI_ADDON_ZIP}
  COMMAND ${CMAKE_COMMAND} -E rm -f ${KAGAMI_ADDON_ZIP}
  COMMAND ${CMAKE_COMMAND} -E tar cf ${KAGAMI_ADDON_ZIP} --format=zip -- kagami
  WORKING_DIRECTORY ${CMAKE_BINARY_DIR}/addon
  DEPENDS ${KAGAMI_STAGED_FILES} ${KAGAMI_STAGED_ASSETS} ${KAGAMI_STAGED_MODELS} kagami_native
          $<TARGET_FILE:kagami_native>
  COMMENT "Zipping the Blender add-on to ${KAGAMI_ADDON_ZIP}" VERBATIM)
add_custom_target(addon_zip ALL DEPENDS ${KAGAMI_ADDON_ZIP})
if(TARGET landmark_models)
  add_dependencies(addon_zip landmark_models)
endif()

# build/kagami-composite: the command-line composite (headless Blender running the staged add-on).
configure_file(${CMAKE_SOURCE_DIR}/tools/kagami-composite.in ${CMAKE_BINARY_DIR}/kagami-composite
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE
  @ONLY)
