# The dashboard in a real browser: Debian's Chromium, headless, driven by puppeteer-core (pinned
# in package-lock.json, installed into the build tree by the first test). The dashboard test
# starts its own nbflipd daemons and skips (exit 77) only when Chromium is not installed.
set(_deps "${CMAKE_BINARY_DIR}/browser-tests")
add_test(NAME Browser.NpmPackages
         COMMAND /bin/sh "${CMAKE_CURRENT_SOURCE_DIR}/install.sh" "${CMAKE_CURRENT_SOURCE_DIR}"
                 "${_deps}")
set_tests_properties(Browser.NpmPackages PROPERTIES FIXTURES_SETUP browser_npm
                     SKIP_RETURN_CODE 77 TIMEOUT 600)
add_test(NAME Browser.Dashboard
         COMMAND node "${CMAKE_CURRENT_SOURCE_DIR}/dashboard.test.mjs")
set_tests_properties(Browser.Dashboard PROPERTIES
  FIXTURES_REQUIRED browser_npm SKIP_RETURN_CODE 77 TIMEOUT 900
  ENVIRONMENT "NBFLIPD=$<TARGET_FILE:nbflipd>;NBFLIP_BROWSER_DEPS=${_deps};NBFLIP_SCREENSHOTS=${CMAKE_BINARY_DIR}/browser-screenshots")
