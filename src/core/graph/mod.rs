//! Graph algorithms of the fault-tolerance mechanism: Prim (Algorithm 1) and Hungarian (Algorithm 2).
