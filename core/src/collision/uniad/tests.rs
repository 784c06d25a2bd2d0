//! Cells computed by hand from UniAD's formulas (see the module docs).

use super::*;
use crate::trajectory::HORIZON;

fn grid_with(cells: &[(usize, usize)]) -> BevOccupancy {
    let mut g = BevOccupancy::new();
    for &(r, c) in cells {
        g.set(r, c);
    }
    g
}

#[test]
fn nuscenes_ego_box_is_rows_97_to_104_and_cols_98_to_101() {
    // Rows: (-2.042 + 0.5 + 49.75) / 0.5 = 96.416 .. (2.042 + 0.5 + 49.75) / 0.5 = 104.584.
    // Columns: (-0.925 + 49.75) / 0.5 = 97.65 .. (0.925 + 49.75) / 0.5 = 101.35.
    let ego = UniadEgoBox::from_footprint(&EgoFootprint::NUSCENES);
    assert_eq!(ego.rows, (97, 104));
    assert_eq!(ego.cols, (98, 101));
    assert_eq!(ego.cell_count(), 32, "UniAD's comment: (n_future, 32, 2)");
}

#[test]
fn ego_box_cells_at_a_waypoint() {
    let ego = UniadEgoBox::from_footprint(&EgoFootprint::NUSCENES);
    let at_origin = Vec2::ZERO;
    // Inside corners.
    for cell in [(97, 98), (104, 101), (100, 99)] {
        assert!(ego.collides(at_origin, &grid_with(&[cell])), "{cell:?}");
    }
    // Just outside each side.
    for cell in [(96, 98), (105, 100), (100, 97), (100, 102)] {
        assert!(!ego.collides(at_origin, &grid_with(&[cell])), "{cell:?}");
    }
    // (1.2, 3.7): rows int(7.4 + 97..=104) = 104..=111, cols int(2.4 + 98..=101) = 100..=103.
    let p = Vec2::new(1.2, 3.7);
    assert!(ego.collides(p, &grid_with(&[(104, 100)])));
    assert!(ego.collides(p, &grid_with(&[(111, 103)])));
    assert!(!ego.collides(p, &grid_with(&[(103, 100)])));
    assert!(!ego.collides(p, &grid_with(&[(112, 103)])));
    assert!(!ego.collides(p, &grid_with(&[(104, 99)])));
    // Negative offsets: x = -0.3 gives int(-0.6 + 98) = 97 as the first column.
    let p = Vec2::new(-0.3, 0.0);
    assert!(ego.collides(p, &grid_with(&[(97, 97)])));
    assert!(!ego.collides(p, &grid_with(&[(97, 101)])));
}

#[test]
fn off_grid_cells_clip_to_the_edge_as_uniad_does() {
    let ego = UniadEgoBox::from_footprint(&EgoFootprint::NUSCENES);
    // 60 m ahead is off the grid; UniAD clips the rows to 199.
    assert!(ego.collides(Vec2::new(0.0, 60.0), &grid_with(&[(199, 99)])));
    assert!(!ego.collides(Vec2::new(0.0, 60.0), &grid_with(&[(198, 99)])));
    assert!(ego.collides(Vec2::new(-80.0, 0.0), &grid_with(&[(100, 0)])));
}

#[test]
fn waypoint_cell_truncates_toward_zero() {
    assert_eq!(
        point_cell(Vec2::ZERO),
        Some((99, 99)),
        "(0 + 49.75) / 0.5 = 99.5 -> 99"
    );
    assert_eq!(
        point_cell(Vec2::new(-49.9, 0.0)),
        Some((99, 0)),
        "-0.3 truncates to 0"
    );
    assert_eq!(
        point_cell(Vec2::new(-50.3, 0.0)),
        None,
        "-1.1 truncates to -1"
    );
    assert_eq!(point_cell(Vec2::new(50.2, 0.0)), Some((99, 199)));
    assert_eq!(point_cell(Vec2::new(50.25, 0.0)), None);
    assert_eq!(point_cell(Vec2::new(0.0, 10.0)), Some((119, 99)));
}

#[test]
fn agent_boxes_fill_like_cv2_fillpoly() {
    // Corners x = -1, 1 -> indices round((x + 50) * 2) = 98, 102; y = 8, 12 -> 116, 124.
    let mut g = BevOccupancy::new();
    g.fill_box(&OrientedBox::axis_aligned(Vec2::new(0.0, 10.0), 4.0, 2.0).unwrap());
    assert_eq!(g.count(), 9 * 5);
    assert!(g.get(116, 98) && g.get(124, 102) && g.get(120, 100));
    assert!(!g.get(115, 100) && !g.get(125, 100) && !g.get(120, 97) && !g.get(120, 103));
    // Halves round to even: x = +-0.25 -> 99.5 -> 100 and 100.5 -> 100: a one-column box.
    let mut g = BevOccupancy::new();
    g.fill_box(&OrientedBox::axis_aligned(Vec2::new(0.0, 0.0), 1.0, 0.5).unwrap());
    assert_eq!(g.count(), 3, "rows 99..=101 of column 100");
    assert!(g.get(99, 100) && g.get(100, 100) && g.get(101, 100));
    // A box rotated 45 degrees fills a diamond.
    let mut g = BevOccupancy::new();
    let d = OrientedBox::new(
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 1.0),
        2.0_f32.sqrt(),
        2.0_f32.sqrt(),
    )
    .unwrap();
    g.fill_box(&d);
    // Corners at (+-1, 0), (0, +-1) -> indices (98, 100), (102, 100), (100, 98), (100, 102).
    assert_eq!(g.count(), 13, "the diamond |dr| + |dc| <= 2");
    assert!(g.get(100, 100) && g.get(100, 98) && g.get(98, 100) && g.get(99, 99));
    assert!(!g.get(98, 99) && !g.get(99, 98));
}

#[test]
fn ground_truth_collisions_exclude_the_step() {
    let ego = UniadEgoBox::from_footprint(&EgoFootprint::NUSCENES);
    let truth = Trajectory::<HORIZON>::new(core::array::from_fn(|i| {
        Vec2::new(0.0, 2.0 * (i as f32 + 1.0))
    }))
    .unwrap();
    let plan = Trajectory::<HORIZON>::new(core::array::from_fn(|i| {
        Vec2::new(3.0, 2.0 * (i as f32 + 1.0))
    }))
    .unwrap();
    let mut grids: [BevOccupancy; HORIZON] = core::array::from_fn(|_| BevOccupancy::new());
    // Step 0: an obstacle on the plan's waypoint cell only: plan y = 2 -> row int(51.75*2)=103,
    // x = 3 -> column int(52.75 * 2) = 105.
    grids[0].set(103, 105);
    // Step 1: an obstacle under both the plan and the truth: the step is excluded.
    let truth_row = 4 * 2 + 100; // inside the truth's box at y = 4
    grids[1].set(truth_row, 99);
    grids[1].set(107, 107);
    let r = uniad_collisions(&plan, &truth, &grids, &ego);
    assert_eq!(r.point, [true, false, false, false, false, false]);
    assert_eq!(r.boxed, [true, false, false, false, false, false]);
    assert_eq!(r.excluded, [false, true, false, false, false, false]);
}

#[test]
fn a_rotated_car_covers_its_outline_cells_as_cv2_fill_poly_does() {
    // The case of issue 17: a 4.6 m x 1.9 m car 0.1 rad off the y axis at (0, 10).
    // cv2.fillPoly on the rounded corners sets 41 cells (OpenCV 4.10); the
    // cell-centre rule sets 31.
    let b = OrientedBox::from_yaw(Vec2::new(0.0, 10.0), 1.670_796_3, 4.6, 1.9).unwrap();
    let mut g = BevOccupancy::new();
    g.fill_box(&b);
    assert_eq!(g.count(), 41);
}

#[test]
fn uniad_ego_box_is_its_own_whatever_the_footprint() {
    assert_eq!(UniadEgoBox::uniad().cell_count(), 32);
    assert_eq!(
        UniadEgoBox::uniad(),
        UniadEgoBox::from_footprint(&EgoFootprint::NUSCENES)
    );
    // A 1.5 m wide footprint puts the lateral edges exactly on cell centres 98 and 101:
    // skimage counts both.
    let f = EgoFootprint {
        length: 4.0,
        width: 1.5,
        center_offset: 0.0,
    };
    assert_eq!(UniadEgoBox::from_footprint(&f).cols, (98, 101));
}

#[test]
fn absent_agents_leave_no_trace_in_the_occupancy() {
    let b = OrientedBox::from_yaw(Vec2::new(0.0, 10.0), 0.0, 4.0, 2.0).unwrap();
    let mut boxes = [Some(b); HORIZON];
    boxes[3] = None;
    let mut grids: [BevOccupancy; HORIZON] = core::array::from_fn(|_| BevOccupancy::new());
    rasterize_occupancy(&[OccupancyForecast { boxes }], &mut grids);
    assert!(grids[2].count() > 0);
    assert_eq!(grids[3].count(), 0);
}
