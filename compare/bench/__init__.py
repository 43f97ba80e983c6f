"""The benchmark harness: one case per process (case), resumable grids (sweep), costs against n
(costs), the one registry of the seeds' claims and the hard cases (claims, of protocol.Claim), the
bench targets (targets, floors), the effects benchmark (effects), the report (report) and the march
speed probe (march_speed_probe). It uses the library, never the command line or the demo."""
