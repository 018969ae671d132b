//! Vectors recycled between a controller's steps, so that its steady state
//! allocates nothing: plans, candidates and multipliers are taken from the
//! pool and given back when a step is done with them.

/// A free list of `f64` vectors, each with room for the longest vector
/// the controller handles.
#[derive(Debug, Default)]
pub(crate) struct VecPool {
    free: Vec<Vec<f64>>,
    capacity: usize,
}

impl VecPool {
    /// A pool of `vectors` vectors with room for `capacity` values each,
    /// made here, and room for `2 · vectors` of them (those the solvers
    /// made too) before its free list grows. A step needs new vectors only
    /// when more than `vectors` are in use at once.
    pub(crate) fn new(capacity: usize, vectors: usize) -> Self {
        let mut free = Vec::with_capacity(2 * vectors);
        free.extend((0..vectors).map(|_| Vec::with_capacity(capacity)));
        Self { free, capacity }
    }

    /// An empty vector with room for the pool's capacity.
    pub(crate) fn take(&mut self) -> Vec<f64> {
        self.free
            .pop()
            .unwrap_or_else(|| Vec::with_capacity(self.capacity))
    }

    /// `len` zeros.
    pub(crate) fn zeros(&mut self, len: usize) -> Vec<f64> {
        let mut v = self.take();
        v.resize(len, 0.0);
        v
    }

    /// A copy of `from`.
    pub(crate) fn copy(&mut self, from: &[f64]) -> Vec<f64> {
        let mut v = self.take();
        v.extend_from_slice(from);
        v
    }

    /// Takes `v` back (emptied); a vector without the pool's room is
    /// dropped instead.
    pub(crate) fn give(&mut self, mut v: Vec<f64>) {
        if v.capacity() >= self.capacity {
            v.clear();
            self.free.push(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::VecPool;

    #[test]
    fn a_given_vector_is_taken_again_with_its_room() {
        let mut pool = VecPool::new(8, 0);
        let v = pool.copy(&[1.0, 2.0]);
        let at = v.as_ptr();
        pool.give(v);
        let w = pool.zeros(8);
        assert_eq!((w.as_ptr(), w.as_slice()), (at, [0.0; 8].as_slice()));
        // Too small to keep: dropped, not pooled.
        pool.give(Vec::with_capacity(2));
        pool.give(w);
        assert_eq!(pool.free.len(), 1);
    }

    #[test]
    fn a_pool_starts_with_its_vectors_made() {
        let mut pool = VecPool::new(8, 3);
        assert_eq!(pool.free.len(), 3);
        let taken: Vec<_> = (0..3).map(|_| pool.take()).collect();
        assert!(taken.iter().all(|v| v.is_empty() && v.capacity() >= 8));
        assert!(pool.free.is_empty());
    }
}
