openapi: 3.0.3
info:
  title: nbflipd
  version: 0.1.0
  description: |
    The nbflip liquid simulation daemon: submit scene jobs, follow their progress, download the
    result volumes. Every error is an RFC 9457 `application/problem+json` document. When the
    daemon runs with a token (`--token-file` or `NBFLIP_TOKEN`), every route but `/healthz`
    needs `Authorization: Bearer <token>`.
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
paths:
  /healthz:
    get:
      summary: Liveness; answers as soon as the port is bound
      security: []
      responses:
        "200":
          description: The daemon is up
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: {type: string, enum: [ok]}
  /metrics:
    get:
      summary: Prometheus text format
      description: |
        nbflip_jobs{status}, nbflip_queue_depth, nbflip_event_streams, nbflip_frames_total,
        nbflip_solver_seconds_total, nbflip_http_requests_total{route,method,status}.
      responses:
        "200":
          description: Metrics
          content:
            text/plain:
              schema: {type: string}
        "401": {$ref: "#/components/responses/Problem"}
  /v1/jobs:
    post:
      summary: Submit a scene job
      description: |
        The body is the scene JSON (DESIGN section 3), or multipart/form-data with a part named
        `scene` and one part per uploaded mesh; a scene's `"mesh": "NAME"` refers to the part
        named NAME (.obj, .stl or .ply by the part's filename). `builtin:bunny` needs no upload.
      parameters:
        - name: Idempotency-Key
          in: header
          required: false
          description: Same key and same body return the same job (200); same key, other body is 422.
          schema: {type: string, maxLength: 255}
      requestBody:
        required: true
        content:
          application/json:
            schema: {type: object}
          multipart/form-data:
            schema:
              type: object
              required: [scene]
              properties:
                scene: {type: string, format: binary}
              additionalProperties: {type: string, format: binary}
      responses:
        "201":
          description: Queued
          headers:
            Location: {schema: {type: string}, description: "/v1/jobs/{id}"}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "200":
          description: An earlier submission with the same Idempotency-Key and body
          headers:
            Location: {schema: {type: string}}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "400": {$ref: "#/components/responses/Problem"}
        "401": {$ref: "#/components/responses/Problem"}
        "411": {$ref: "#/components/responses/Problem"}
        "413": {$ref: "#/components/responses/Problem"}
        "415": {$ref: "#/components/responses/Problem"}
        "422": {$ref: "#/components/responses/Problem"}
        "429":
          description: The queue is full
          headers:
            Retry-After: {schema: {type: integer}}
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
        "503": {$ref: "#/components/responses/Problem"}
    get:
      summary: List jobs, newest first
      parameters:
        - name: status
          in: query
          schema: {$ref: "#/components/schemas/Status"}
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 1000, default: 100}
      responses:
        "200":
          description: Jobs
          content:
            application/json:
              schema:
                type: object
                properties:
                  jobs: {type: array, items: {$ref: "#/components/schemas/Job"}}
                  count: {type: integer}
        "400": {$ref: "#/components/responses/Problem"}
        "401": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      summary: One job with its progress
      responses:
        "200":
          description: The job
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
    delete:
      summary: Cancel the job if active and remove it with its outputs
      responses:
        "204": {description: Removed}
        "202":
          description: Running; removed once the solver has stopped (within one substep)
          content:
            application/json:
              schema:
                type: object
                required: [id, deleted, pending]
                properties:
                  id: {type: string}
                  deleted: {type: boolean, enum: [true]}
                  pending: {type: boolean, description: the files go once the solver has stopped}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/cancel:
    parameters:
      - $ref: "#/components/parameters/JobId"
    post:
      summary: Cancel a queued or running job; finished frames are kept
      responses:
        "202":
          description: Cancelled (queued) or cancelling (running, stops within one substep)
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/events:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      summary: Server-Sent Events (status, progress, frame); ends at a terminal status
      description: |
        Every event has an `id:` (its sequence number in the job's stored event log).
        `Last-Event-ID` (header, or the `last_event_id` query parameter) replays the events after
        it. Comment lines are sent as keep-alives.
      parameters:
        - name: Last-Event-ID
          in: header
          schema: {type: integer, minimum: 0}
        - name: last_event_id
          in: query
          schema: {type: integer, minimum: 0}
      responses:
        "200":
          description: The event stream
          content:
            text/event-stream:
              schema: {type: string}
        "400": {$ref: "#/components/responses/Problem"}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "503": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/stats:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      summary: The stats lines (stats.jsonl) as a JSON array, one object per frame
      responses:
        "200":
          description: Stats
          content:
            application/json:
              schema: {type: array, items: {type: object}}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/frames:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      summary: Finished frames with their file URLs
      responses:
        "200":
          description: Frames
          content:
            application/json:
              schema:
                type: object
                properties:
                  count: {type: integer}
                  frames:
                    type: array
                    items:
                      type: object
                      properties:
                        frame: {type: integer}
                        time: {type: number}
                        files:
                          type: object
                          additionalProperties: {type: string, description: URL}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/frames/{n}/{file}:
    parameters:
      - $ref: "#/components/parameters/JobId"
      - name: n
        in: path
        required: true
        schema: {type: integer, minimum: 0}
      - name: file
        in: path
        required: true
        schema:
          type: string
          enum: [surface.vdb, velocity.vdb, surface.obj, surface.ply, fields.h5, particles.h5,
                 preview.png]
    get:
      summary: Download one file of a finished frame (streamed; single byte ranges)
      parameters:
        - name: Range
          in: header
          schema: {type: string, example: "bytes=0-1023"}
        - name: If-None-Match
          in: header
          schema: {type: string}
      responses:
        "200":
          description: The whole file
          headers:
            ETag: {schema: {type: string}}
            Content-Length: {schema: {type: integer}}
          content:
            application/octet-stream:
              schema: {type: string, format: binary}
        "206":
          description: The requested range
          headers:
            Content-Range: {schema: {type: string}}
          content:
            application/octet-stream:
              schema: {type: string, format: binary}
        "304": {description: Not modified (If-None-Match)}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "416": {$ref: "#/components/responses/Problem"}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  parameters:
    JobId:
      name: id
      in: path
      required: true
      schema: {type: string, pattern: "^[0-9a-f]{32}$"}
  responses:
    Problem:
      description: An RFC 9457 problem
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
  schemas:
    Status:
      type: string
      enum: [queued, running, succeeded, failed, cancelled]
    Problem:
      type: object
      required: [type, title, status, detail]
      properties:
        type: {type: string, example: "urn:nbflip:problem:invalid-scene"}
        title: {type: string}
        status: {type: integer}
        detail: {type: string}
        errors:
          type: array
          description: For invalid scenes, the problems with their JSON pointers (the first 100)
          maxItems: 100
          items:
            type: object
            properties:
              pointer: {type: string, example: /domain/resolution}
              reason: {type: string}
        error_count:
          type: integer
          minimum: 1
          description: How many problems were found (errors lists the first 100); set with errors
    Progress:
      type: object
      properties:
        frame: {type: integer, nullable: true, description: last frame on disk}
        frames: {type: integer}
        fraction: {type: number, minimum: 0, maximum: 1}
        sim_time: {type: number}
        eta_seconds: {type: number, nullable: true, description: mean of recent frame wall times x frames left}
    Job:
      type: object
      properties:
        id: {type: string}
        name: {type: string}
        status: {$ref: "#/components/schemas/Status"}
        progress: {$ref: "#/components/schemas/Progress"}
        created_at: {type: string, format: date-time}
        started_at: {type: string, format: date-time, nullable: true}
        finished_at: {type: string, format: date-time, nullable: true}
        error: {type: string, nullable: true}
        cancel_requested: {type: boolean}
        links:
          type: object
          properties:
            self: {type: string}
            events: {type: string}
            stats: {type: string}
            frames: {type: string}
            cancel: {type: string}
