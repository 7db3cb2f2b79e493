openapi: 3.1.0
info:
  title: auvswarm
  version: 0.1.0
  summary: AUV-swarm formation-control simulation sessions, and the graph algorithms behind them.
  description: |
    Every error answer, from any route (unknown routes and wrong methods included), is the
    envelope `{"error": {"code": "...", "message": "..."}}`; `code` is stable and one of the
    values of `ErrorCode`, `message` is for people and says where the problem is.

    When the server is started with a token (`AUVSWARM_TOKEN`), every route but `/healthz`
    and `/readyz` requires `Authorization: Bearer <token>`; without a token, no route does.

    Every response carries an `x-request-id` header: the client's own, if it sent one, or a
    fresh UUID. Request bodies reject unknown fields, so `additionalProperties: false` holds.
  license:
    name: MIT OR Apache-2.0
    identifier: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
security:
  - bearerAuth: []
# Which schema each JSON file in api/examples/ must validate against, by file-name
# pattern; a test checks every example file matches one pattern and validates.
x-example-files:
  "prim-*.json": "#/components/schemas/PrimRequest"
  "hungarian-*.json": "#/components/schemas/HungarianRequest"
paths:
  /healthz:
    get:
      operationId: healthz
      summary: Liveness
      description: 200 while the process can answer at all. Never requires a token.
      tags: [operations]
      security: []
      responses:
        "200":
          description: Alive.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/StatusResponse"
              example: { "status": "ok" }
        default:
          $ref: "#/components/responses/Error"
  /readyz:
    get:
      operationId: readyz
      summary: Readiness
      description: 200 while accepting work; 503 `shutting_down` from the moment shutdown begins. Never requires a token.
      tags: [operations]
      security: []
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/StatusResponse"
              example: { "status": "ready" }
        "503":
          $ref: "#/components/responses/Error"
        default:
          $ref: "#/components/responses/Error"
  /metrics:
    get:
      operationId: metrics
      summary: Prometheus metrics
      description: |
        Text exposition format 0.0.4: `auvswarm_http_requests_total{method,route,status}`,
        `auvswarm_http_request_duration_seconds{route}` (histogram),
        `auvswarm_algorithm_solve_duration_seconds{algorithm}` (histogram),
        `auvswarm_algorithm_solves_in_flight`, `auvswarm_ready`. Routes are the matched
        templates (`unmatched` for unknown paths), so label cardinality is bounded.
        Requires the token when one is configured (scrapers can send bearer tokens).
      tags: [operations]
      responses:
        "200":
          description: Metrics.
          content:
            text/plain:
              schema:
                type: string
        "401":
          $ref: "#/components/responses/Error"
        default:
          $ref: "#/components/responses/Error"
  /openapi.yaml:
    get:
      operationId: openapi
      summary: This document
      tags: [operations]
      responses:
        "200":
          description: The OpenAPI 3.1 document the server was built with.
          content:
            application/yaml:
              schema:
                description: An OpenAPI document (a YAML mapping).
                type: object
                required: [openapi, info, paths]
        "401":
          $ref: "#/components/responses/Error"
        default:
          $ref: "#/components/responses/Error"
  /v1/algorithms/prim:
    post:
      operationId: prim
      summary: Minimum spanning tree (Prim)
      description: |
        The same request and response as `auvswarm prim`. Give exactly one of `cost` (a
        dense symmetric matrix; `null` = no link) or `positions` (3-D points; the weight is
        the Euclidean distance, computed on the fly). The tree is rooted at `root`
        (default 0); ties go to the lowest index. Matrices over `max_matrix_dim` (default
        2000) rows or columns, or more than `max_points` (default 10000) positions, are
        refused with 413 `matrix_too_large`; bodies over 64 MiB with 413 `payload_too_large`.
      tags: [algorithms]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/PrimRequest"
            examples:
              paper_comm_loss:
                summary: The paper's leader + AUV-2..5 after AUV-1 loses communication (total 19).
                value:
                  cost:
                    - [0, 5, 8.54400374531753, 8.54400374531753, 12]
                    - [5, 0, 4, 7.211102550927978, 8.54400374531753]
                    - [8.54400374531753, 4, 0, 6, 5]
                    - [8.54400374531753, 7.211102550927978, 6, 0, 5]
                    - [12, 8.54400374531753, 5, 5, 0]
              positions:
                summary: Three points on a line.
                value:
                  positions: [[0, 0, 0], [3, 4, 0], [6, 8, 0]]
                  root: 0
      responses:
        "200":
          description: The tree.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/PrimResponse"
        "400":
          $ref: "#/components/responses/Error"
        "401":
          $ref: "#/components/responses/Error"
        "413":
          $ref: "#/components/responses/Error"
        "415":
          $ref: "#/components/responses/Error"
        "422":
          $ref: "#/components/responses/Error"
        default:
          $ref: "#/components/responses/Error"
  /v1/algorithms/hungarian:
    post:
      operationId: hungarian
      summary: Minimum-cost assignment (Hungarian)
      description: |
        The same request and response as `auvswarm hungarian`. Exact assignment for an n x m
        cost matrix (square or rectangular: min(n, m) pairs), `null` = forbidden pair,
        optional `maximize`. No complete assignment avoiding forbidden pairs is 422
        `infeasible`; a non-finite or ragged matrix is 422 `invalid_input`. Size limits as
        for Prim.
      tags: [algorithms]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/HungarianRequest"
            examples:
              paper:
                summary: The paper's reassignment of AUV-2..5 to the new slots (cost 13).
                value:
                  cost:
                    - [0, 3, 6, 5]
                    - [4, 5, 7.211102550927978, 3]
                    - [7.211102550927978, 5, 4, 3]
                    - [8.54400374531753, 8, 8.54400374531753, 4]
                  maximize: false
      responses:
        "200":
          description: The assignment.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/HungarianResponse"
        "400":
          $ref: "#/components/responses/Error"
        "401":
          $ref: "#/components/responses/Error"
        "413":
          $ref: "#/components/responses/Error"
        "415":
          $ref: "#/components/responses/Error"
        "422":
          $ref: "#/components/responses/Error"
        default:
          $ref: "#/components/responses/Error"
  /v1/sessions/{id}/stream:
    get:
      operationId: stream_session
      summary: Live session stream (WebSocket)
      description: |
        Upgrades to a WebSocket (`Connection: Upgrade`, `Upgrade: websocket`) carrying the
        session's state (decimated to `rate_hz`, filtered to `vehicles`, with every
        controller trigger instant since the previous frame), its events and status
        changes, and accepting `subscribe`, `inject` and `control` frames. The protocol,
        with example frames in both directions and the close codes (1000 session deleted,
        1001 server shutting down, 1008 protocol abuse), is in `api/websocket.md`.
        The request is checked before the upgrade, so refusals are ordinary error
        envelopes: a bad query or a GET without the upgrade headers is 400, an unknown
        session 404, a session at its subscriber limit (default 256) 429. Browsers, which
        cannot set headers on a WebSocket, may pass the token as `?token=`.
      tags: [sessions]
      security:
        - bearerAuth: []
        - queryToken: []
      parameters:
        - name: id
          in: path
          required: true
          description: Session id.
          schema:
            type: string
        - name: rate_hz
          in: query
          required: false
          description: State frames per second, 0.1 to 60; default 20.
          schema:
            type: number
            minimum: 0.1
            maximum: 60
        - name: vehicles
          in: query
          required: false
          description: Comma-separated follower ids to stream (e.g. `1,3,5`); default all.
          schema:
            type: string
            pattern: "^[0-9]+(,[0-9]+)*$"
        - name: token
          in: query
          required: false
          description: The bearer token, for clients that cannot set headers.
          schema:
            type: string
      responses:
        "101":
          description: Switching protocols; the stream protocol of `api/websocket.md` follows.
        "400":
          $ref: "#/components/responses/Error"
        "401":
          $ref: "#/components/responses/Error"
        "404":
          $ref: "#/components/responses/Error"
        "429":
          $ref: "#/components/responses/Error"
        "503":
          $ref: "#/components/responses/Error"
        default:
          $ref: "#/components/responses/Error"
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: Required only when the server is started with `AUVSWARM_TOKEN`.
    queryToken:
      type: apiKey
      in: query
      name: token
      description: The same token as a query parameter; accepted on the WebSocket stream only.
  responses:
    Error:
      description: An error, as the envelope.
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/ErrorEnvelope"
          example:
            error:
              code: invalid_input
              message: "invalid request body at cost[0][1]: invalid type: string \"x\", expected f64 at line 1 column 17"
  schemas:
    ErrorCode:
      type: string
      description: |
        Stable error codes: `malformed_json` 400 (not JSON, or a number out of range such as
        1e999), `bad_request` 400, `unauthorized` 401, `not_found` 404,
        `method_not_allowed` 405, `conflict` 409, `payload_too_large` 413,
        `matrix_too_large` 413, `unsupported_media_type` 415, `invalid_input` 422 (wrong
        shape or type, unknown or missing field, bad value), `infeasible` 422,
        `too_many_requests` 429, `internal` 500, `shutting_down` 503, `timeout` 503 (the
        request ran past its time budget, default 30 s).
      enum:
        - malformed_json
        - bad_request
        - unauthorized
        - not_found
        - method_not_allowed
        - conflict
        - payload_too_large
        - matrix_too_large
        - unsupported_media_type
        - invalid_input
        - infeasible
        - too_many_requests
        - internal
        - shutting_down
        - timeout
    ErrorEnvelope:
      type: object
      additionalProperties: false
      required: [error]
      properties:
        error:
          type: object
          additionalProperties: false
          required: [code, message]
          properties:
            code:
              $ref: "#/components/schemas/ErrorCode"
            message:
              type: string
    StatusResponse:
      type: object
      additionalProperties: false
      required: [status]
      properties:
        status:
          type: string
          enum: [ok, ready]
    Weight:
      description: A cost; `null` marks a missing link or forbidden pair.
      type: [number, "null"]
    CostMatrix:
      type: array
      description: Rows of costs; all rows the same length.
      items:
        type: array
        items:
          $ref: "#/components/schemas/Weight"
    Position:
      type: array
      description: x, y, z, metres, earth-fixed frame.
      items:
        type: number
      minItems: 3
      maxItems: 3
    PrimRequest:
      type: object
      additionalProperties: false
      description: Exactly one of `cost` or `positions`.
      properties:
        cost:
          description: Dense symmetric cost matrix, n x n, non-negative and finite where present.
          anyOf:
            - $ref: "#/components/schemas/CostMatrix"
            - type: "null"
        positions:
          description: n points; weights are their Euclidean distances.
          type: [array, "null"]
          items:
            $ref: "#/components/schemas/Position"
        root:
          description: Root vertex, default 0.
          type: [integer, "null"]
          minimum: 0
    Edge:
      type: object
      additionalProperties: false
      required: [from, to, weight]
      properties:
        from:
          type: integer
          minimum: 0
        to:
          type: integer
          minimum: 0
        weight:
          type: number
    PrimResponse:
      type: object
      additionalProperties: false
      required: [parent, edges, total, solve_ms]
      properties:
        parent:
          description: Each vertex's parent; `null` for the root.
          type: array
          items:
            type: [integer, "null"]
            minimum: 0
        edges:
          description: Tree edges in the order Prim adds them, oriented away from the root.
          type: array
          items:
            $ref: "#/components/schemas/Edge"
        total:
          type: number
        solve_ms:
          description: Wall time of the algorithm alone (parsing and validation excluded), ms.
          type: number
    HungarianRequest:
      type: object
      additionalProperties: false
      required: [cost]
      properties:
        cost:
          $ref: "#/components/schemas/CostMatrix"
        maximize:
          description: Maximize the total instead of minimizing it; default false.
          type: boolean
    HungarianResponse:
      type: object
      additionalProperties: false
      required: [assignment, total, solve_ms]
      properties:
        assignment:
          description: For each row, its column, or `null` when the row is left out (more rows than columns).
          type: array
          items:
            type: [integer, "null"]
            minimum: 0
        total:
          type: number
        solve_ms:
          description: Wall time of the algorithm alone (parsing and validation excluded), ms.
          type: number
