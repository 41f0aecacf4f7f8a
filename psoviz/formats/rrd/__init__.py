"""The Rerun recording (.rrd): schema, recorder, static scene, blueprints, reader, diff."""
