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

set(KAGAMI_ADDON_ZIP ${CMAKE_BINARY_DIR}/kagami-addon.zip CACHE INTERNAL "")
add_custom_command(OUTPUT ${KAGAMI_ADDON_ZIP}
  COMMAND ${CMAKE_COMMAND} -E rm -f ${KAGAMI_ADDON_ZIP}
  COMMAND ${CMAKE_COMMAND} -E tar cf ${KAGAMI_ADDON_ZIP} --format=zip -- kagami
  WORKING_DIRECTORY ${CMAKE_BINARY_DIR}/addon
  DEPENDS ${KAGAMI_STAGED_FILES} kagami_native $<TARGET_FILE:kagami_native>
  COMMENT "Zipping the Blender add-on to ${KAGAMI_ADDON_ZIP}" VERBATIM)
add_custom_target(addon_zip ALL DEPENDS ${KAGAMI_ADDON_ZIP})
