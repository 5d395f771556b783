# cgtool: tumbler-cg (issue 4). Targets are added as the module is built.
