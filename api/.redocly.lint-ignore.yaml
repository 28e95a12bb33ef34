# Redocly's linter (tests/contract: `redocly lint` must report no warnings) skips these two
# findings of its recommended rules, each on purpose:
# - info-license: the project has not chosen a licence; naming one is not the API document's call.
# - operation-4xx-response on /healthz: the liveness probe has no client error to report (it takes
#   no input and needs no token); inventing a 4XX response would make the contract untrue.
openapi.yaml:
  info-license:
    - '#/info'
  operation-4xx-response:
    - '#/paths/~1healthz/get/responses'
