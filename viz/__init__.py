"""Stage 9, seeing fields and plans: meshcat replays of robot paths (live or static HTML),
matplotlib figures of 2D fields, C-spaces and workspaces, and the headless-browser capture the
tests use. Installed as ``cspace_geodesic.viz``; imports any stage up to ``evaluation``."""
