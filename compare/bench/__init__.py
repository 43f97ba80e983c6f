"""The benchmark harness: one case per process (case), resumable grids (sweep), the seeds'
claims (claims), hard cases (hardcases) and the report (report). It uses the library, never
the command line."""
