/* Anchor of the as_proto library: the idlc-generated activesense.c is compiled into it. */
