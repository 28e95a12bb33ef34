openapi: 3.0.3
info:
  title: nbflipd
  version: 0.1.0
  description: |
    The nbflip liquid simulation daemon: submit scene jobs, follow their progress, download the
    result volumes. Every error is an RFC 9457 `application/problem+json` document. When the
    daemon runs with a token (`--token-file` or `NBFLIP_TOKEN`), every route but `/healthz`
    and the dashboard's files (`/`, `/ui/...`, which hold no secret) needs
    `Authorization: Bearer <token>`.
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
paths:
  /healthz:
    get:
      operationId: getHealth
      summary: Liveness; answers as soon as the port is bound, and says whether the job store answers
      security: []
      responses:
        "200":
          description: The daemon is up and its job store answers
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Health"}
        "503":
          description: The daemon is up but its job store (the PostgreSQL database) cannot be reached
          content:
            application/json:
              schema: {$ref: "#/components/schemas/HealthStoreUnreachable"}
  /metrics:
    get:
      operationId: getMetrics
      summary: Prometheus text format
      description: |
        nbflip_jobs{status}, nbflip_queue_depth, nbflip_event_streams, nbflip_node_running_jobs{node}
        (every node of a shared store), nbflip_lease_renewals_total, nbflip_takeovers_total,
        nbflip_leases_lost_total, nbflip_frames_total, nbflip_solver_seconds_total,
        nbflip_http_requests_total{route,method,status}.
      responses:
        "200":
          description: Metrics
          content:
            # The Prometheus exposition format's own media type, as the daemon sends it.
            text/plain; version=0.0.4:
              schema: {type: string}
        "401": {$ref: "#/components/responses/Problem"}
  /v1/jobs:
    post:
      operationId: createJob
      summary: Submit a scene job
      description: |
        The body is the scene JSON (docs/ARCHITECTURE.md section 3), or multipart/form-data with a part named
        `scene` and one part per uploaded mesh; a scene's `"mesh": "NAME"` refers to the part
        named NAME (.obj, .stl or .ply by the part's filename). `builtin:bunny` needs no upload.
      parameters:
        - name: Idempotency-Key
          in: header
          required: false
          description: Same key and same body return the same job (200); same key, other body is 422.
          schema: {type: string, maxLength: 255}
          example: 3f2c9a40-dam-break-1
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: "#/components/schemas/Scene"}
            example:
              name: tiny_dam
              domain: {min: [0, 0, 0], max: [1, 1, 0.25], resolution: 8}
              time: {duration: 0.0666667, fps: 30}
              fluids: [{shape: box, min: [0, 0, 0], max: [0.25, 0.5, 0.25]}]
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
        "507":
          description: >-
            The disk holding the job store is full (type urn:nbflip:problem:insufficient-storage);
            nothing was stored. The same request succeeds once space is freed.
          headers:
            Retry-After: {schema: {type: integer}}
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
    get:
      operationId: listJobs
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
      operationId: getJob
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
      operationId: deleteJob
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
      operationId: cancelJob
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
      operationId: getJobEvents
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
      operationId: getJobStats
      summary: The stats lines (stats.jsonl) as a JSON array, one object per frame
      responses:
        "200":
          description: Stats
          content:
            application/json:
              schema: {type: array, items: {$ref: "#/components/schemas/StatsLine"}}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/frames:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      operationId: listJobFrames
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
        description: The frame number (0 is the initial state)
        schema: {type: integer, minimum: 0}
        example: 0
      - name: file
        in: path
        required: true
        description: Which of the frame's files
        example: surface.obj
        schema:
          type: string
          enum: [surface.vdb, velocity.vdb, surface.obj, surface.ply, fields.h5, fields.xmf,
                 particles.h5, particles.xmf, preview.png]
    get:
      operationId: getFrameFile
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
          content: &frameFileTypes
            # By the file's extension: .vdb, .obj, .ply, .h5, .xmf (XDMF), .png.
            application/octet-stream:
              schema: {type: string, format: binary}
            model/obj:
              schema: {type: string, format: binary}
            application/x-ply:
              schema: {type: string, format: binary}
            application/x-hdf5:
              schema: {type: string, format: binary}
            application/xml:
              schema: {type: string}
            image/png:
              schema: {type: string, format: binary}
        "206":
          description: The requested range
          headers:
            Content-Range: {schema: {type: string}}
          content: *frameFileTypes
        "304": {description: Not modified (If-None-Match)}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "416": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/scene:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      operationId: getJobScene
      summary: The scene the job runs, normalised (every default filled in)
      responses:
        "200":
          description: The scene
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Scene"}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
  /v1/jobs/{id}/inputs/{name}:
    parameters:
      - $ref: "#/components/parameters/JobId"
      - name: name
        in: path
        required: true
        description: |
          A mesh the job was submitted with, by the name its scene uses (`"mesh": "tank.obj"`,
          percent-encoded; the name may hold a `/`). Only the job's own uploads are found: the
          name is looked up among them, never joined to a path. Built-in meshes are under
          `/ui/builtin/`.
        schema: {type: string}
        example: tank.obj
    get:
      operationId: getJobInput
      summary: A mesh uploaded with the job (read-only; streamed; single byte ranges)
      parameters:
        - name: Range
          in: header
          schema: {type: string, example: "bytes=0-1023"}
        - name: If-None-Match
          in: header
          schema: {type: string}
      responses:
        "200":
          description: The mesh as it was uploaded, typed by its format
          headers:
            ETag: {schema: {type: string}}
            Content-Length: {schema: {type: integer}}
          content:
            model/obj:
              schema: {type: string, format: binary}
            model/stl:
              schema: {type: string, format: binary}
            application/x-ply:
              schema: {type: string, format: binary}
        "206": {description: The requested range}
        "304": {description: Not modified (If-None-Match)}
        "401": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "416": {$ref: "#/components/responses/Problem"}
  /:
    get:
      operationId: getDashboard
      summary: The browser dashboard (web/), public; the page asks for the token it needs
      description: |
        Served with a Content-Security-Policy that allows only the daemon's own scripts, styles
        and connections (no inline script), `X-Content-Type-Options: nosniff`,
        `X-Frame-Options: DENY` and `Referrer-Policy: no-referrer`; so are the files under /ui/.
      security: []
      responses:
        "200":
          description: The dashboard's page
          content:
            text/html; charset=utf-8:
              schema: {type: string}
        "404": {$ref: "#/components/responses/Problem"}
  /ui/{path}:
    parameters:
      - name: path
        in: path
        required: true
        description: |
          A file of the installed web folder (`share/nbflip/web`, or `--web-dir`), or
          `builtin/NAME.obj`, a mesh shipped for `builtin:NAME` obstacles. Only these types are
          served; a path that leaves the folder is not found.
        schema: {type: string}
        example: app.css
    get:
      operationId: getDashboardFile
      summary: A file of the dashboard (script, style, example scene, shipped mesh)
      security: []
      parameters:
        - name: If-None-Match
          in: header
          schema: {type: string}
      responses:
        "200":
          description: The file, by its extension
          headers:
            ETag: {schema: {type: string}}
          content:
            text/html; charset=utf-8:
              schema: {type: string}
            text/css; charset=utf-8:
              schema: {type: string}
            text/javascript; charset=utf-8:
              schema: {type: string}
            application/json:
              schema: {type: object}
            image/svg+xml:
              schema: {type: string}
            model/obj:
              schema: {type: string}
        "304": {description: Not modified (If-None-Match)}
        "404": {$ref: "#/components/responses/Problem"}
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
      description: The job's id (32 hex digits), as createJob returned it
      schema: {type: string, pattern: "^[0-9a-f]{32}$"}
      example: 8f14e45fceea167a5a36dedd4bea2543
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
    StatsLine:
      type: object
      description: One line of stats.jsonl (README, "Output layout"); later versions may add keys.
      properties:
        frame: {type: integer}
        time: {type: number, description: simulated seconds at the end of the frame}
        particles: {type: integer}
        liquid_volume: {type: number, description: "m^3, from the level set"}
        kinetic_energy: {type: number, description: "J"}
        substeps: {type: integer}
        pcg_iterations: {type: integer, description: max over the frame's substeps}
        pcg_residual: {type: number, description: max over the frame's substeps}
        wall_seconds: {type: number}
        phase_seconds:
          type: object
          additionalProperties: {type: number}
        bytes_written: {type: integer}
        files:
          type: array
          items: {type: string, description: "path relative to the run directory, frames/<kind>_NNNN.<ext>"}
    Progress:
      type: object
      properties:
        frame: {type: integer, nullable: true, description: last frame on disk}
        frames: {type: integer}
        fraction: {type: number, minimum: 0, maximum: 1}
        sim_time: {type: number}
        eta_seconds: {type: number, nullable: true, description: mean of recent frame wall times x frames left}
    Health:
      type: object
      properties:
        status: {type: string, enum: [ok]}
        store:
          type: object
          properties:
            kind: {type: string, enum: [sqlite, postgresql]}
            reachable: {type: boolean}
    HealthStoreUnreachable:
      type: object
      properties:
        status: {type: string, enum: [store-unreachable]}
        store:
          type: object
          properties:
            kind: {type: string, enum: [sqlite, postgresql]}
            reachable: {type: boolean}
            detail: {type: string, description: why the store cannot be reached}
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
        node: {type: string, nullable: true, description: "the node (nbflipd --node-name) that runs or ran the job; null while queued"}
        attempts: {type: integer, description: "times a node started the job (more than 1 after a restart or a takeover)"}
        links:
          type: object
          properties:
            self: {type: string}
            events: {type: string}
            stats: {type: string}
            frames: {type: string}
            cancel: {type: string}
    # BEGIN generated by scripts/embed_scene_schema.py from api/scene.schema.json
    Scene: {"title": "nbflip scene", "description": "A liquid simulation scene for nbflip and nbflipd (docs/ARCHITECTURE.md section 3). SI units, y is up. Every field but domain, time and at least one fluid or emitter has a default. Unknown keys are errors. `nbflip validate SCENE.json` checks a scene completely (some rules, such as unique keyframe times, the speed between keyframes and shapes inside the domain, are beyond what a schema can say). Every number that reaches the solver is bounded: the solver keeps positions and velocities in float, so the bounds keep every product it forms (velocity x time step, velocity squared, density x gravity x depth, cell size cubed) far inside the float range, and they lie beyond any liquid this incompressible model describes.", "type": "object", "additionalProperties": false, "required": ["domain", "time"], "anyOf": [{"required": ["fluids"], "properties": {"fluids": {"minItems": 1}}}, {"required": ["emitters"], "properties": {"emitters": {"minItems": 1}}}], "properties": {"name": {"description": "A name for job listings: 1 to 100 printable characters.", "type": "string", "minLength": 1, "maxLength": 100, "pattern": "^[^\\u0000-\\u001f\\u007f-\\u009f]*$", "default": "scene"}, "domain": {"description": "The simulated box.", "type": "object", "additionalProperties": false, "required": ["min", "max"], "properties": {"min": {"description": "Minimum corner (m).", "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "max": {"description": "Maximum corner (m); greater than min on every axis. The longest side must be at least 0.001 m: below a millimetre surface tension, which this solver does not model, rules every flow, and the cube of a far smaller cell underflows float.", "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "resolution": {"description": "Cells along the longest side; the cell size is longest side / resolution. The whole grid may hold at most 2e8 cells.", "type": "integer", "minimum": 4, "maximum": 1024, "default": 64}, "boundary": {"description": "What each face of the domain is: a solid wall or open (liquid leaves).", "type": "object", "additionalProperties": false, "properties": {"x-": {"default": "wall", "allOf": [{"$ref": "#/components/schemas/SceneBoundary"}]}, "x+": {"default": "wall", "allOf": [{"$ref": "#/components/schemas/SceneBoundary"}]}, "y-": {"default": "wall", "allOf": [{"$ref": "#/components/schemas/SceneBoundary"}]}, "y+": {"default": "open", "allOf": [{"$ref": "#/components/schemas/SceneBoundary"}]}, "z-": {"default": "wall", "allOf": [{"$ref": "#/components/schemas/SceneBoundary"}]}, "z+": {"default": "wall", "allOf": [{"$ref": "#/components/schemas/SceneBoundary"}]}}}}}, "gravity": {"description": "Acceleration (m/s^2), each component at most 1000 (100 g) in size: liquid falling the whole domain then stays below 7 km/s.", "items": {"minimum": -1000, "maximum": 1000}, "default": [0, -9.81, 0], "allOf": [{"$ref": "#/components/schemas/SceneVec3"}]}, "time": {"description": "How long to simulate and how often to write a frame. The frame count round(duration * fps) must be between 1 and 100000.", "type": "object", "additionalProperties": false, "required": ["duration"], "properties": {"duration": {"description": "Simulated time (s).", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 100000}, "fps": {"description": "Frames per second of simulated time.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 1000, "default": 30}}}, "solver": {"description": "How the liquid is simulated.", "type": "object", "additionalProperties": false, "properties": {"method": {"description": "pic, flip, apic, or nbflip (Narrow Band FLIP: particles only in a band below the surface).", "enum": ["pic", "flip", "apic", "nbflip"], "default": "nbflip"}, "flip_ratio": {"description": "FLIP share of the particle velocity update (1 = pure FLIP, 0 = PIC).", "type": "number", "minimum": 0, "maximum": 1, "default": 0.97}, "particles_per_cell": {"description": "Seeding density (particles per cell). NB-FLIP's resampling holds each cell of its band between this and a quarter more.", "type": "integer", "minimum": 1, "maximum": 64, "default": 8}, "narrow_band": {"description": "NB-FLIP bands, in cells (Ferstl et al. 2016).", "type": "object", "additionalProperties": false, "properties": {"width": {"description": "Band width R: particles live where -R <= phi <= 0.", "type": "number", "minimum": 1, "maximum": 20, "default": 3}, "combination": {"description": "Combination band r: grid faces with phi >= -r take the particle velocity. At most width.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 20, "default": 2}}}, "cfl": {"description": "Most cells a particle may travel in one substep.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 20, "default": 3}, "max_substeps": {"description": "Substeps per frame at most; past this a substep exceeds the CFL limit.", "type": "integer", "minimum": 1, "maximum": 1000, "default": 16}, "pressure": {"description": "The pressure solve (preconditioned conjugate gradient).", "type": "object", "additionalProperties": false, "properties": {"tolerance": {"description": "Relative residual ||r|| / ||b|| to reach.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 1, "exclusiveMaximum": true, "default": 1e-06}, "max_iterations": {"description": "Iterations at most per solve.", "type": "integer", "minimum": 1, "maximum": 100000, "default": 1000}, "preconditioner": {"description": "Preconditioner of the conjugate gradient: mic0 (modified incomplete Cholesky, serial), multigrid (geometric V-cycle, parallel, iterations nearly independent of resolution) or none.", "enum": ["mic0", "multigrid", "none"], "default": "multigrid"}}}, "density": {"description": "Liquid density (kg/m^3); pressure comes out in Pa. Liquids range from 71 (hydrogen) to 13534 (mercury); between 1 and 1e5 the pressure rho g depth stays between float's normal numbers and its range.", "type": "number", "minimum": 1, "maximum": 100000, "default": 1000}, "seed": {"description": "Seeds the particle jitter: the same seed gives the same run.", "type": "integer", "minimum": 0, "maximum": 4294967295, "default": 1}, "volume_correction": {"description": "Hold the liquid volume to its target (initial volume + what emitters added - what left through open faces; stats.jsonl target_volume): each substep the surface rebuilt from the particles is moved by the one distance (at most half a cell) that gives it the target volume, and a divergence source in the pressure solve, proportional to the relative volume error found before that move with integral action (Kim et al. 2007), moves the liquid itself back. false leaves the volume to the level set, as before this option existed.", "type": "boolean", "default": true}, "volume_correction_gain": {"description": "Proportional gain kp of the volume correction (1/s): the fraction of the relative volume error removed per second (the integral gain is kp^2/10). Larger holds the volume tighter during splashes; each substep removes at most half the error.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 1000, "default": 10}}}, "fluids": {"description": "Liquid present at the start.", "type": "array", "items": {"$ref": "#/components/schemas/SceneFluid"}, "default": []}, "emitters": {"description": "Sources that keep adding liquid between start and end.", "type": "array", "items": {"$ref": "#/components/schemas/SceneEmitter"}, "default": []}, "obstacles": {"description": "Solid bodies, static or moving, that the liquid flows around.", "type": "array", "items": {"$ref": "#/components/schemas/SceneObstacle"}, "default": []}, "output": {"description": "What is written for each frame (docs/ARCHITECTURE.md section 4).", "type": "object", "additionalProperties": false, "properties": {"every": {"description": "Write frame outputs every N frames.", "type": "integer", "minimum": 1, "default": 1}, "surface_vdb": {"description": "frames/surface_NNNN.vdb: the liquid level set.", "type": "boolean", "default": true}, "velocity_vdb": {"description": "frames/velocity_NNNN.vdb: the velocity grid.", "type": "boolean", "default": false}, "velocity_in_surface": {"description": "Also write the cell-centred velocity grid \"velocity\" (m/s) inside frames/surface_NNNN.vdb beside \"surface\", one file per frame for motion blur; needs surface_vdb.", "type": "boolean", "default": false}, "surface_mesh": {"description": "frames/surface_NNNN.obj or .ply: the liquid surface mesh, or none.", "enum": ["obj", "ply", "none"], "default": "obj"}, "fields_h5": {"description": "frames/fields_NNNN.h5: phi, pressure, velocity, solid_phi.", "type": "boolean", "default": false}, "particles_h5": {"description": "frames/particles_NNNN.h5: particle positions and velocities.", "type": "boolean", "default": false}, "preview_png": {"description": "frames/preview_NNNN.png: a picture to judge at a glance.", "type": "boolean", "default": true}, "checkpoint_every": {"description": "Frames between checkpoints (for --resume); 0 = never.", "type": "integer", "minimum": 0, "default": 10}, "up_axis": {"description": "The up axis of every output file (VDB, OBJ/PLY, HDF5, XDMF), written into each as metadata up_axis. The simulation is y-up; \"y\" writes it as is (Houdini, ParaView), \"z\" (Blender) rotates every position, vector and grid by (x, y, z) -> (x, -z, y): +90 degrees about x, right-handed, as Blender's OBJ importer converts.", "enum": ["y", "z"], "default": "y"}}}}}
    SceneVec3: {"description": "[x, y, z]", "type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
    ScenePosition: {"description": "A point or offset (m), each component at most 1e5 (100 km) in size: that holds any scene a 1024-cell grid resolves, and float positions there still resolve 1 cm.", "items": {"minimum": -100000, "maximum": 100000}, "allOf": [{"$ref": "#/components/schemas/SceneVec3"}]}
    SceneVelocity: {"description": "A velocity (m/s), each component at most 1000 in size: the model is incompressible, which water is only well below its speed of sound (1480 m/s), and the bound keeps velocity x frame time and velocity squared far inside the float range.", "items": {"minimum": -1000, "maximum": 1000}, "allOf": [{"$ref": "#/components/schemas/SceneVec3"}]}
    SceneAngles: {"description": "Degrees about x, y, z, each at most 36000 (100 turns) in size.", "items": {"minimum": -36000, "maximum": 36000}, "allOf": [{"$ref": "#/components/schemas/SceneVec3"}]}
    SceneBoundary: {"enum": ["wall", "open"]}
    SceneTransform: {"description": "Pose of the shape: world = translate + R(rotate_deg) * (scale * local).", "type": "object", "additionalProperties": false, "properties": {"translate": {"description": "Offset (m).", "default": [0, 0, 0], "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "scale": {"description": "One positive factor for all axes, or one per axis; each between 1e-6 and 1e6 (micrometre to kilometre units and back).", "oneOf": [{"type": "number", "minimum": 1e-06, "maximum": 1000000.0}, {"type": "array", "items": {"type": "number", "minimum": 1e-06, "maximum": 1000000.0}, "minItems": 3, "maxItems": 3}], "default": [1, 1, 1]}, "rotate_deg": {"description": "Degrees about x, then y, then z (R = Rz Ry Rx).", "default": [0, 0, 0], "allOf": [{"$ref": "#/components/schemas/SceneAngles"}]}}}
    SceneShape: {"description": "A box (min, max), a sphere (center, radius) or a triangle mesh (mesh), posed by transform. The keys shared by fluids, emitters and obstacles; each of those closes the object.", "required": ["shape"], "properties": {"shape": {"description": "Which kind of shape; only its own keys are allowed.", "enum": ["box", "sphere", "mesh"]}, "min": {"description": "box: minimum corner (m).", "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "max": {"description": "box: maximum corner (m); greater than min on every axis.", "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "center": {"description": "sphere: center (m).", "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "radius": {"description": "sphere: radius (m), at most 1e5 like a coordinate.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 100000}, "mesh": {"description": "mesh: \"builtin:bunny\", a path relative to the scene file (OBJ, STL or PLY) for the CLI, or the name of an uploaded part for nbflipd.", "type": "string", "minLength": 1}, "transform": {"$ref": "#/components/schemas/SceneTransform"}}}
    SceneMotion: {"description": "Rigid motion on top of the transform: linear (constant velocity and spin) or keyframes (linear interpolation).", "type": "object", "additionalProperties": false, "required": ["type"], "properties": {"type": {"enum": ["linear", "keyframes"]}, "velocity": {"description": "linear: velocity (m/s).", "allOf": [{"$ref": "#/components/schemas/SceneVelocity"}]}, "angular_velocity_deg": {"description": "linear: spin (deg/s) about the shape's translate point; each component at most 36000 (100 turns a second) in size.", "items": {"minimum": -36000, "maximum": 36000}, "default": [0, 0, 0], "allOf": [{"$ref": "#/components/schemas/SceneVec3"}]}, "keys": {"description": "keyframes: poses over time; each t at most once. Sorted by t when read. Between neighbouring keys the body may move at most 1000 m/s and turn at most 36000 deg/s along or about any axis, as a linear motion may.", "type": "array", "minItems": 1, "items": {"type": "object", "additionalProperties": false, "required": ["t"], "properties": {"t": {"description": "Time (s).", "type": "number", "minimum": 0, "maximum": 100000}, "translate": {"description": "Offset at t; defaults to the shape's transform.", "allOf": [{"$ref": "#/components/schemas/ScenePosition"}]}, "rotate_deg": {"description": "Rotation at t; defaults to the shape's transform.", "allOf": [{"$ref": "#/components/schemas/SceneAngles"}]}}}}}}
    SceneFluid: {"description": "Liquid filling a shape at the start. Fluids do not move: for liquid from a moving source use an emitter with a motion. A box or sphere must reach into the domain.", "type": "object", "properties": {"velocity": {"description": "Initial velocity (m/s).", "default": [0, 0, 0], "allOf": [{"$ref": "#/components/schemas/SceneVelocity"}]}}, "allOf": [{"$ref": "#/components/schemas/SceneShape"}]}
    SceneEmitter: {"description": "A shape that fills with liquid between start and end. A static box or sphere must reach into the domain.", "type": "object", "properties": {"velocity": {"description": "Velocity of the emitted liquid (m/s).", "default": [0, 0, 0], "allOf": [{"$ref": "#/components/schemas/SceneVelocity"}]}, "start": {"description": "When emission starts (s).", "type": "number", "minimum": 0, "maximum": 100000, "default": 0}, "end": {"description": "When emission ends (s); greater than start. Defaults to the duration.", "type": "number", "minimum": 0, "exclusiveMinimum": true, "maximum": 100000}, "motion": {"$ref": "#/components/schemas/SceneMotion"}}, "allOf": [{"$ref": "#/components/schemas/SceneShape"}]}
    SceneObstacle: {"description": "A solid body.", "type": "object", "properties": {"motion": {"$ref": "#/components/schemas/SceneMotion"}}, "allOf": [{"$ref": "#/components/schemas/SceneShape"}]}
    # END generated
