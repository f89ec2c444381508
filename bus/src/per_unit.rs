//! One value per controller, indexed by unit rather than by position.

use std::ops::{Index, IndexMut};

use crate::UnitId;

/// A value for each of the five controllers (every unit but the plant), in
/// frame order, indexed by [`UnitId`]: `got[UnitId::Mg2Ecu]`, not `got[4]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct PerUnit<T>([T; 5]);

/// A controller's place in frame order (the plant has none: it is never a
/// controller, and indexing with it is a bug the debug build catches).
fn slot(u: UnitId) -> usize {
    debug_assert!(u != UnitId::Plant, "the plant is not a controller");
    u.index().saturating_sub(1)
}

impl<T> PerUnit<T> {
    /// The values in frame order (driver, hvc_ecu, engine_ecu, mg1_ecu, mg2_ecu).
    pub const fn new(values: [T; 5]) -> PerUnit<T> {
        PerUnit(values)
    }

    /// A value for each controller from `f`.
    pub fn from_fn(mut f: impl FnMut(UnitId) -> T) -> PerUnit<T> {
        PerUnit(std::array::from_fn(|i| f(UnitId::CONTROLLERS[i])))
    }

    /// Each controller with its value, in frame order.
    pub fn iter(&self) -> impl Iterator<Item = (UnitId, &T)> {
        UnitId::CONTROLLERS.into_iter().zip(self.0.iter())
    }

    /// The values, in frame order.
    pub fn values(&self) -> impl Iterator<Item = &T> {
        self.0.iter()
    }

    /// Each value through `f`.
    pub fn map<U>(&self, mut f: impl FnMut(UnitId, &T) -> U) -> PerUnit<U> {
        PerUnit::from_fn(|u| f(u, &self[u]))
    }

    /// The values in frame order, as an array.
    pub fn into_array(self) -> [T; 5] {
        self.0
    }
}

impl PerUnit<bool> {
    /// Bit `i` set for the `i`-th controller in frame order that is `true`
    /// (the `_bits` fields of the frames).
    pub fn bits(&self) -> u32 {
        self.0.iter().enumerate().fold(0, |b, (i, &on)| b | ((on as u32) << i))
    }

    /// Whether any is `true`.
    pub fn any(&self) -> bool {
        self.0.iter().any(|&b| b)
    }
}

impl<T> Index<UnitId> for PerUnit<T> {
    type Output = T;
    fn index(&self, u: UnitId) -> &T {
        &self.0[slot(u)]
    }
}

impl<T> IndexMut<UnitId> for PerUnit<T> {
    fn index_mut(&mut self, u: UnitId) -> &mut T {
        &mut self.0[slot(u)]
    }
}

impl<T> From<[T; 5]> for PerUnit<T> {
    fn from(values: [T; 5]) -> PerUnit<T> {
        PerUnit(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexed_by_unit_in_frame_order() {
        let mut p = PerUnit::from_fn(|u| u.name().len());
        assert_eq!(p[UnitId::Driver], 6);
        p[UnitId::Mg2Ecu] = 0;
        assert_eq!(p.into_array(), [6, 7, 10, 7, 0]);
        let on = PerUnit::new([true, false, false, false, true]);
        assert_eq!(on.bits(), 0b10001);
        assert_eq!(
            on.iter().filter(|(_, b)| **b).map(|(u, _)| u).collect::<Vec<_>>(),
            [UnitId::Driver, UnitId::Mg2Ecu]
        );
    }
}
