"""The live view of a running graph over the Foxglove WebSocket protocol: the view itself
(live.py: what is forwarded and derived), what it draws on the camera frames (overlay.py), its
settings and a protocol client (client.py: the bench's and the tests' connection)."""
