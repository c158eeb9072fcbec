use super::*;

fn decl(id: &str, form_toml: &str) -> ArchDecl {
    ArchDecl {
        id: id.into(),
        name: None,
        short_name: None,
        color: None,
        form: toml::from_str(form_toml).unwrap(),
    }
}

#[test]
fn the_catalogue_lists_every_handle_once_in_order() {
    for (i, d) in CATALOGUE.iter().enumerate() {
        assert_eq!(d.arch, Arch::ALL[i], "{}", d.id);
        assert!(d.arch.is_catalogued());
        assert_eq!(Arch::from_id(d.id), Some(d.arch));
        assert_eq!(Arch::from_id(d.fork_name), Some(d.arch));
        assert_eq!(Arch::from_id(d.paper_name), Some(d.arch));
        assert_eq!(
            d.arch.declared_form(),
            None,
            "catalogue cells keep id-only hashes"
        );
    }
    let ids: std::collections::BTreeSet<&str> = CATALOGUE.iter().map(|d| d.id).collect();
    assert_eq!(ids.len(), CATALOGUE.len());
}

#[test]
fn mirrored_needs_mirrored_halves() {
    let width = 128;
    for robot in [Robot::WALKER2D, Robot::HALF_CHEETAH, Robot::ANT] {
        for arch in [Arch::MIRRORED_SHALLOW, Arch::MIRRORED_DEEP] {
            let e = layout(arch, robot, width).unwrap_err();
            assert_eq!((e.arch, e.robot), (arch, robot));
        }
    }
    // every other pair builds
    for robot in Robot::ALL {
        for arch in Arch::ALL {
            assert_eq!(
                layout(arch, robot, width).is_ok(),
                !arch.is_mirrored() || robot == Robot::HUMANOID,
                "{robot} {arch}"
            );
        }
    }
    let l = layout(Arch::MIRRORED_DEEP, Robot::HUMANOID, width).unwrap();
    assert_eq!(l.coverage()[..4], [2, 2, 2, 1]);
}

#[test]
fn a_catalogue_form_declared_under_a_new_id_builds_the_same_actor() {
    for d in &CATALOGUE {
        let form = d.form.clone().unwrap();
        let text = toml::to_string(&form).unwrap();
        let id = format!("same-as-{}", d.id);
        let declared = Arch::declare(decl(&id, &text)).unwrap();
        assert!(!declared.is_catalogued());
        assert_eq!(declared.declared_form(), Some(form));
        for robot in Robot::ALL {
            assert_eq!(
                layout(declared, robot, 128).ok(),
                layout(d.arch, robot, 128).ok(),
                "{id} on {robot}"
            );
        }
    }
}

#[test]
fn declaring_again_keeps_the_handle_and_other_layers_are_refused() {
    let a = Arch::declare(decl(
        "test-redeclare",
        "commander = 1\ncontrollers = \"parts\"",
    ))
    .unwrap();
    let again = ArchDecl {
        name: Some("Re-Declared".into()),
        ..decl("test-redeclare", "commander = 1\ncontrollers = \"parts\"")
    };
    assert_eq!(Arch::declare(again).unwrap(), a);
    assert_eq!(a.paper_name(), "Re-Declared");
    assert_eq!(a.short_name(), "test-redeclare");
    let other = decl("test-redeclare", "commander = 2\ncontrollers = \"parts\"");
    assert_eq!(
        Arch::declare(other),
        Err(DeclareError::Conflict("test-redeclare".into()))
    );
    let e = Arch::declare(decl("Balanced", "commander = 1\ncontrollers = \"parts\""));
    assert!(matches!(e, Err(DeclareError::Catalogued(_))), "{e:?}");
    let e = Arch::declare(decl("has space", "commander = 1\ncontrollers = \"parts\""));
    assert!(matches!(e, Err(DeclareError::BadId(_))), "{e:?}");
}

#[test]
fn an_id_read_from_a_file_is_a_handle_whose_layers_come_with_its_declaration() {
    let a: Arch = serde_json::from_str("\"test-named-first\"").unwrap();
    assert_eq!(a.form(), None);
    let e = layout(a, Robot::ANT, 128).unwrap_err();
    assert!(e.reason.contains("declaration was not read"), "{e}");
    let b = Arch::declare(decl(
        "test-named-first",
        "commander = 1\ncontrollers = \"parts\"",
    ))
    .unwrap();
    assert_eq!(a, b);
    assert!(layout(a, Robot::ANT, 128).is_ok());
    assert_eq!(serde_json::to_string(&a).unwrap(), "\"test-named-first\"");
    assert_eq!(
        serde_json::to_string(&Arch::BASELINE).unwrap(),
        "\"baseline\""
    );
}

#[test]
fn declared_ones_sort_after_the_catalogue_by_id() {
    let z = Arch::declare(decl(
        "test-order-z",
        "commander = 2\ncontrollers = \"none\"",
    ))
    .unwrap();
    let a = Arch::declare(decl(
        "test-order-a",
        "commander = 2\ncontrollers = \"none\"",
    ))
    .unwrap();
    let mut v = vec![z, Arch::MIRRORED_DEEP, a, Arch::BASELINE];
    v.sort();
    assert_eq!(v, vec![Arch::BASELINE, Arch::MIRRORED_DEEP, a, z]);
}

#[test]
fn checkpoints_encode_the_catalogue_as_the_enum_did_and_declared_ones_by_id() {
    let cfg = bincode::config::standard();
    // The enum's encoding: its variant index (bincode's varint of 0..9 is one byte).
    for (i, a) in Arch::ALL.into_iter().enumerate() {
        let b = bincode::serde::encode_to_vec(a, cfg).unwrap();
        assert_eq!(b, vec![i as u8], "{a}");
        let (back, _): (Arch, usize) = bincode::serde::decode_from_slice(&b, cfg).unwrap();
        assert_eq!(back, a);
    }
    let d = Arch::declare(decl(
        "test-bincode",
        "commander = 1\ncontrollers = \"parts\"",
    ))
    .unwrap();
    let b = bincode::serde::encode_to_vec(d, cfg).unwrap();
    let (back, _): (Arch, usize) = bincode::serde::decode_from_slice(&b, cfg).unwrap();
    assert_eq!(back, d);
    assert!(String::from_utf8_lossy(&b).contains("test-bincode"));
}
