# exo_panel parameters (the `exo_panel` node: the operator panel's web page and HTTP API).
/**:
  ros__parameters:
    host: "127.0.0.1"                # address the page is served on; 127.0.0.1 = this computer only; 0.0.0.0 opens it
                                     # to the exo's own network (every request then needs the token)
    port: 8080                       # TCP port of the page and the API
    token_file: ""                   # the bearer token's file (made at the first start, mode 0600); "" = ~/.config/exo_panel/token
    live_rate_hz: 25.0               # frames per s of the live stream (the plots)
    status_stale_s: 3.0              # s after which a status its node stopped repeating counts as gone
    service_timeout_s: 2.0           # s the panel waits for a service of the graph before it answers 503
