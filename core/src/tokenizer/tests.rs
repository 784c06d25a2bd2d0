use super::*;
use crate::trajectory::HORIZON;
use proptest::prelude::*;

fn tok() -> TrajectoryTokenizer {
    TrajectoryTokenizer::new(
        AxisBins::new(-16.0, 16.0, 256).unwrap(),
        AxisBins::new(-4.0, 64.0, 256).unwrap(),
        1000,
    )
    .unwrap()
}

/// Half a bin, plus the rounding of the decoded centre (2 ulp of the range's largest end).
fn tolerance(a: &AxisBins) -> f64 {
    let end = a.min().abs().max(a.max().abs());
    let ulp = f64::from(f32::from_bits(end.to_bits() + 1) - end);
    f64::from(a.width()) / 2.0 + 2.0 * ulp
}

fn sequence(t: &TrajectoryTokenizer, traj: &Trajectory) -> [u32; 14] {
    let mut out = [0u32; 14];
    assert_eq!(t.encode(traj).write_tokens(&mut out), Ok(14));
    out
}

fn in_range_traj() -> impl Strategy<Value = Trajectory> {
    prop::array::uniform6((-16.0f32..=16.0, -4.0f32..=64.0))
        .prop_map(|pts| Trajectory::new(pts.map(|(x, y)| Vec2::new(x, y))).unwrap())
}

fn any_traj() -> impl Strategy<Value = Trajectory> {
    prop::array::uniform6((-100.0f32..100.0, -100.0f32..100.0))
        .prop_map(|pts| Trajectory::new(pts.map(|(x, y)| Vec2::new(x, y))).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn round_trip_within_half_a_bin(traj in in_range_traj()) {
        let t = tok();
        let enc = t.encode(&traj);
        prop_assert!(enc.clamped.is_clean());
        let back: Trajectory = t.decode(&sequence(&t, &traj)).unwrap();
        for (a, b) in traj.points().iter().zip(back.points()) {
            prop_assert!((f64::from(a.x) - f64::from(b.x)).abs() <= tolerance(t.x_axis()));
            prop_assert!((f64::from(a.y) - f64::from(b.y)).abs() <= tolerance(t.y_axis()));
        }
        // Decoding is a fixed point: bin centres encode to the same bins.
        prop_assert_eq!(t.encode(&back).bins, enc.bins);
    }

    #[test]
    fn clamping_is_reported_exactly(traj in any_traj()) {
        let t = tok();
        let enc = t.encode(&traj);
        let mut expected = 0u16;
        let mut first = None;
        for (i, p) in traj.points().iter().enumerate() {
            for (axis, v, a) in [(Axis::X, p.x, t.x_axis()), (Axis::Y, p.y, t.y_axis())] {
                if v < a.min() || v > a.max() {
                    expected += 1;
                    first.get_or_insert((i as u8, axis));
                }
            }
        }
        prop_assert_eq!(enc.clamped.count, expected);
        prop_assert_eq!(enc.clamped.first, first);
        // Clamped values land in the end bins.
        for (p, [bx, by]) in traj.points().iter().zip(enc.bins.iter()) {
            if p.x < -16.0 { prop_assert_eq!(*bx, 0); }
            if p.x > 16.0 { prop_assert_eq!(*bx, 255); }
            if p.y < -4.0 { prop_assert_eq!(*by, 0); }
            if p.y > 64.0 { prop_assert_eq!(*by, 255); }
        }
    }

    #[test]
    fn every_corruption_is_rejected_with_its_error(
        traj in in_range_traj(),
        pos in 1usize..13,
        junk in any::<u32>(),
        cut in 0usize..14,
    ) {
        let t = tok();
        let l = t.layout();
        let good = sequence(&t, &traj);
        let decode = |s: &[u32]| t.decode::<HORIZON>(s);

        // Truncation anywhere.
        let err = decode(&good[..cut]).unwrap_err();
        match cut {
            0 => prop_assert_eq!(err, TokenError::Empty),
            _ => prop_assert_eq!(err, TokenError::MissingEot),
        }

        // A foreign id in place of a bin token.
        let foreign = if junk >= l.offset && junk < l.offset + l.len() { l.offset + l.len() + junk % 7 } else { junk };
        let mut s = good;
        s[pos] = foreign;
        prop_assert_eq!(decode(&s), Err(TokenError::OutOfVocabulary { index: pos, id: foreign }));

        // A bin of the wrong axis.
        let mut s = good;
        let due = if pos % 2 == 1 { Axis::X } else { Axis::Y };
        let wrong = if due == Axis::X { l.y_token((junk % 256) as u16) } else { l.x_token((junk % 256) as u16) };
        s[pos] = wrong;
        prop_assert_eq!(decode(&s), Err(TokenError::WrongAxis { index: pos, id: wrong, expected: due }));

        // SOT inside, EOT too early.
        let mut s = good;
        s[pos] = l.sot();
        prop_assert_eq!(decode(&s), Err(TokenError::UnexpectedSot { index: pos }));
        let mut s = good;
        s[pos] = l.eot();
        prop_assert_eq!(decode(&s[..=pos]), Err(TokenError::WrongLength { expected: 12, found: pos - 1 }));
        prop_assert_eq!(decode(&s), Err(TokenError::WrongLength { expected: 12, found: pos - 1 }));

        // Wrong first token, extra tokens.
        let mut s = good;
        s[0] = junk;
        if junk != l.sot() {
            prop_assert_eq!(decode(&s), Err(TokenError::MissingSot { found: junk }));
        }
        let mut long = [0u32; 15];
        long[..14].copy_from_slice(&good);
        long[14] = junk;
        prop_assert_eq!(decode(&long), Err(TokenError::TrailingTokens { index: 14 }));
    }
}

#[test]
fn too_many_bins_is_wrong_length() {
    let t = tok();
    let traj = Trajectory::<HORIZON>::new([Vec2::new(1.0, 2.0); HORIZON]).unwrap();
    let good = sequence(&t, &traj);
    let mut long = [0u32; 16];
    long[..13].copy_from_slice(&good[..13]);
    long[13] = good[1];
    long[14] = good[2];
    long[15] = t.layout().eot();
    assert_eq!(
        t.decode::<HORIZON>(&long),
        Err(TokenError::WrongLength {
            expected: 12,
            found: 14
        })
    );
}

#[test]
fn layout_places_ids_after_offset() {
    let t = tok();
    let l = t.layout();
    assert_eq!(l.len(), 514);
    assert_eq!(l.classify(999), TokenKind::Foreign);
    assert_eq!(l.classify(1000), TokenKind::Sot);
    assert_eq!(l.classify(1001), TokenKind::Eot);
    assert_eq!(l.classify(1002), TokenKind::X(0));
    assert_eq!(l.classify(1257), TokenKind::X(255));
    assert_eq!(l.classify(1258), TokenKind::Y(0));
    assert_eq!(l.classify(1513), TokenKind::Y(255));
    assert_eq!(l.classify(1514), TokenKind::Foreign);
    assert_eq!(
        TrajectoryTokenizer::new(*t.x_axis(), *t.y_axis(), u32::MAX - 10),
        Err(TokenError::OffsetOverflow)
    );
    let mut small = [0u32; 13];
    let traj = Trajectory::<HORIZON>::new([Vec2::ZERO; HORIZON]).unwrap();
    assert_eq!(
        t.encode(&traj).write_tokens(&mut small),
        Err(TokenError::BufferTooSmall { needed: 14 })
    );
}

#[cfg(feature = "serde")]
#[test]
fn tokenizer_is_serialisable_data() {
    let t = tok();
    let json = serde_json::to_string(&t).unwrap();
    assert_eq!(
        json,
        r#"{"x":{"min":-16.0,"max":16.0,"bins":256},"y":{"min":-4.0,"max":64.0,"bins":256},"offset":1000}"#
    );
    assert_eq!(
        serde_json::from_str::<TrajectoryTokenizer>(&json).unwrap(),
        t
    );
    let bad = json.replace("\"max\":16.0", "\"max\":-17.0");
    assert!(serde_json::from_str::<TrajectoryTokenizer>(&bad).is_err());
}
