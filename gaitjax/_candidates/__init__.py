"""Single frames and frame pairs: the interpretation tree (``tree``), the knowledge that prunes
it (``knowledge``), the padded candidate arrays the searches consume (``candidate_set``), and
the transitions allowed between consecutive frames (``transitions``)."""
