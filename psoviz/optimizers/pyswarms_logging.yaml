# pyswarms reads this (its LOG_CFG) whenever it makes an object: an incremental config that
# names nothing changes nothing, where its default adds handlers to the root logger and
# writes report.log into the working directory. See psoviz/optimizers/pyswarms_backend.py.
version: 1
incremental: true
