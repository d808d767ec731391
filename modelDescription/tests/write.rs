mod common;

use common::full_description;

#[test]
fn full_description_is_valid_and_written_deterministically() {
    let md = full_description();
    assert_eq!(md.rule_violations(), vec![]);
    let first = md.to_xml().unwrap();
    let second = md.clone().to_xml().unwrap();
    assert_eq!(first, second);
    assert!(first.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription "));
}
