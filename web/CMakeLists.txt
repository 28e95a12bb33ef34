# The dashboard's files, laid out as nbflipd serves them (server/Dashboard.cpp): the page itself
# (this folder), three.js from Debian's libjs-three (vendored here, so the page works offline
# and the installed tree needs no JavaScript package), and the example scenes the submit page
# offers. The build tree mirrors the install layout (share/nbflip/web beside bin/), like data/.
set(web_out "${CMAKE_BINARY_DIR}/share/nbflip/web")

file(GLOB_RECURSE web_files CONFIGURE_DEPENDS RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}"
     "${CMAKE_CURRENT_SOURCE_DIR}/*.html" "${CMAKE_CURRENT_SOURCE_DIR}/*.css"
     "${CMAKE_CURRENT_SOURCE_DIR}/*.js" "${CMAKE_CURRENT_SOURCE_DIR}/*.svg")
foreach(f IN LISTS web_files)
  configure_file("${f}" "${web_out}/${f}" COPYONLY)
endforeach()

# three.js r111 (libjs-three, scripts/setup.sh): the ES module build and the example modules the
# 3D view imports (orbit controls; OBJ, PLY and STL, the formats a job's meshes come in), at the
# paths their relative imports expect.
find_path(NBFLIP_THREE_JS_DIR three.module.js PATHS /usr/share/javascript/three NO_DEFAULT_PATH
          DOC "three.js (Debian's libjs-three)")
if(NBFLIP_THREE_JS_DIR)
  configure_file("${NBFLIP_THREE_JS_DIR}/three.module.js"
                 "${web_out}/vendor/three/build/three.module.js" COPYONLY)
  foreach(m controls/OrbitControls loaders/OBJLoader loaders/PLYLoader loaders/STLLoader)
    configure_file("${NBFLIP_THREE_JS_DIR}/examples/jsm/${m}.js"
                   "${web_out}/vendor/three/examples/jsm/${m}.js" COPYONLY)
  endforeach()
  if(EXISTS /usr/share/doc/libjs-three/copyright)
    configure_file(/usr/share/doc/libjs-three/copyright "${web_out}/vendor/three/COPYRIGHT"
                   COPYONLY)
  endif()
else()
  message(WARNING "three.js not found (apt-get install libjs-three, scripts/setup.sh does): "
                  "the dashboard's 3D view will say it is missing")
endif()

# The example scenes, read-only, with the list the submit page reads.
file(GLOB example_scenes CONFIGURE_DEPENDS "${CMAKE_SOURCE_DIR}/client_examples/scenes/*.json")
set(example_names "")
foreach(f IN LISTS example_scenes)
  get_filename_component(name "${f}" NAME_WE)
  configure_file("${f}" "${web_out}/examples/${name}.json" COPYONLY)
  list(APPEND example_names "\"${name}\"")
endforeach()
list(JOIN example_names ", " example_list)
# Written beside, then copied: configure_file leaves the file alone when the list is unchanged.
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/examples-index.json" "{\"examples\": [${example_list}]}\n")
configure_file("${CMAKE_CURRENT_BINARY_DIR}/examples-index.json" "${web_out}/examples/index.json"
               COPYONLY)

install(DIRECTORY "${web_out}/" DESTINATION "${CMAKE_INSTALL_DATADIR}/nbflip/web")
