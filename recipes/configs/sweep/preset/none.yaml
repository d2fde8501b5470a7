# @package _global_
# No prepared sweep: the schema's defaults and the command line.
preset: none
