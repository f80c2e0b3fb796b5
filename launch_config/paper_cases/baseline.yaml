# label: no insert (baseline)
# The paper's silo without the inverted cone.
insert:
  enabled: false
