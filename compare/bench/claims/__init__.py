"""The claims and hard cases the report judges: the seeds' words, each rule in words, its verdict function.
``registry.REGISTRY`` is the one list; ``protocol`` the Claim type and the verdict words a claim may say; one
module per family of claims (costs from sweep records, effects, march, the seeds' own words, hard cases).
"""
