# The API contract checked by independent npm tools (pinned versions, installed into the build
# tree from the npm registry by the first test): Dredd against a live nbflipd, Redocly's lint,
# openapi-typescript's view of the scene body. Each skips (exit 77) when npm is unreachable.
set(_contract "${CMAKE_CURRENT_SOURCE_DIR}/contract_test.py")
add_test(NAME ApiContract.NpmTools COMMAND /usr/bin/python3 ${_contract} tools ${CMAKE_BINARY_DIR})
set_tests_properties(ApiContract.NpmTools PROPERTIES FIXTURES_SETUP npm_tools
                     SKIP_RETURN_CODE 77 TIMEOUT 600)
add_test(NAME ApiContract.Dredd
         COMMAND /usr/bin/python3 ${_contract} dredd ${CMAKE_BINARY_DIR} $<TARGET_FILE:nbflipd>)
add_test(NAME ApiContract.RedoclyLint COMMAND /usr/bin/python3 ${_contract} lint ${CMAKE_BINARY_DIR})
add_test(NAME ApiContract.TypeScriptSceneBody
         COMMAND /usr/bin/python3 ${_contract} typescript ${CMAKE_BINARY_DIR})
set_tests_properties(ApiContract.Dredd ApiContract.RedoclyLint ApiContract.TypeScriptSceneBody
                     PROPERTIES FIXTURES_REQUIRED npm_tools SKIP_RETURN_CODE 77 TIMEOUT 600)
# No tools needed: the embedded scene schema is the current api/scene.schema.json.
add_test(NAME ApiContract.SceneSchemaEmbedded COMMAND /usr/bin/python3 ${_contract} embedded)
