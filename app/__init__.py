"""p2v's application layer: the command line, and later the web server and viewer."""
