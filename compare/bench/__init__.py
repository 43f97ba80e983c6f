"""What the toolkit measures, in rooms: ``runs`` (cases in fresh processes and their records), ``path`` (kept
renderers over a camera path and the crossover), ``targets`` (the bench against peers and floors), ``effects``
(the effects benchmark), ``claims`` (every claim and hard case the report judges) and ``report`` (sections,
plots and findings read from records). ``rules`` holds every threshold a verdict uses. It uses the library,
never the command line or the demo."""
