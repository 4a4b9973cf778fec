//! A growable buffer whose clones keep its capacity.
//!
//! The tracker's scratch lists (flood-fill stacks, a frame's bridges) are sized at
//! construction and never grow past that. A `Vec`'s clone keeps only its length, so a
//! cloned tracker would allocate as soon as one of them grew again; [`Buf`] clones
//! with the source's capacity.

use std::ops::{Deref, DerefMut};

/// A `Vec<T>` whose clone has the same capacity as the original.
#[derive(Debug, Default, PartialEq)]
pub struct Buf<T>(Vec<T>);

impl<T> Buf<T> {
    /// Empty, with room for `n` elements.
    pub fn with_capacity(n: usize) -> Self {
        Buf(Vec::with_capacity(n))
    }
}

impl<T: Clone> Clone for Buf<T> {
    fn clone(&self) -> Self {
        let mut v = Vec::with_capacity(self.0.capacity());
        v.extend_from_slice(&self.0);
        Buf(v)
    }

    fn clone_from(&mut self, source: &Self) {
        self.0.clear();
        if self.0.capacity() < source.0.capacity() {
            self.0.reserve_exact(source.0.capacity());
        }
        self.0.extend_from_slice(&source.0);
    }
}

impl<T> Deref for Buf<T> {
    type Target = Vec<T>;
    fn deref(&self) -> &Vec<T> {
        &self.0
    }
}

impl<T> DerefMut for Buf<T> {
    fn deref_mut(&mut self) -> &mut Vec<T> {
        &mut self.0
    }
}

impl<'a, T> IntoIterator for &'a Buf<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

impl<'a, T> IntoIterator for &'a mut Buf<T> {
    type Item = &'a mut T;
    type IntoIter = std::slice::IterMut<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter_mut()
    }
}

#[cfg(test)]
mod tests {
    use super::Buf;

    #[test]
    fn clones_keep_the_capacity() {
        let mut b: Buf<u32> = Buf::with_capacity(100);
        b.extend([1, 2, 3]);
        let c = b.clone();
        assert_eq!(&c[..], &[1, 2, 3]);
        assert!(c.capacity() >= 100);
        // A plain Vec's clone does not: what this type is for.
        assert!(b.0.clone().capacity() < 100);
        let mut d: Buf<u32> = Buf::with_capacity(1);
        d.clone_from(&b);
        assert_eq!(&d[..], &[1, 2, 3]);
        assert!(d.capacity() >= 100);
    }
}
