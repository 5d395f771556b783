# cgtool tests (issue 4).
